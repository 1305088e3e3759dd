<!-- Plays a log's bag to grid_slam on the topics, paced by the node (slam_log.launch playback:=rosbag
     includes it): rosbag play pauses whenever the bag's time runs more than max_delay s past the last
     ~progress of the node (with ~process_all: each scan handled, and again while it idles or waits for
     a scan's tf), so every scan is mapped in order whatever the node's speed; rate only caps the speed
     when the node is faster. Only the log's topics are played and rosbag publishes the clock: the
     bag's own /clock besides it would step the clock back now and then (grid_slam copes, filling its
     tf buffer from /tf itself with ~process_all, but a tf listener clears its buffer at each step).
       roslaunch offload_nav slam_log_play.launch bag:=/tmp/aces.bag  (grid_slam already running) -->
<launch>
  <arg name="bag" doc="the bag to play (an absolute path: roslaunch starts nodes in ROS_HOME)"/>
  <arg name="node" default="/robot_slam" doc="the grid_slam node that maps the bag (its ~progress paces it)"/>
  <arg name="rate" default="50.0" doc="playback speed cap (rosbag play -r); the node's pace rules below it"/>
  <arg name="max_delay" default="1.0" doc="bag seconds the playback may run ahead of the node"/>
  <arg name="topics" default="/scan /tf /tf_static" doc="the bag's topics played (log2bag's; not its /clock)"/>
  <!-- waits until grid_slam has subscribed to every topic of the bag, so it gets the first scan -->
  <node pkg="rosbag" type="play" name="play" output="screen"
        args="--clock --wait-for-subscribers -q -r $(arg rate) --rate-control-topic $(arg node)/progress --rate-control-max-delay $(arg max_delay) $(arg bag) --topics $(arg topics)"/>
</launch>
