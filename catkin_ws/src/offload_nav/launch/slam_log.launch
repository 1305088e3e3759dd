<!-- grid_slam on a recorded log: a bag made by log2bag (scan, /tf odom -> base_link, /tf_static, /clock).
     By default grid_slam reads the bag itself (~bag): every message in order at the node's own speed,
     so every scan is mapped and the map is the one offline mapping of the same scans gives; it
     republishes the bag's scan, tf and /clock for rviz and keeps the map published when done.
       rosrun offload_nav log2bag aces.clf.bz2 /tmp/aces.bag
       roslaunch offload_nav slam_log.launch bag:=/tmp/aces.bag method:=graph rviz:=true
     playback:=rosbag instead plays the bag on the topics (the live path: rosbag play paced by the
     node's ~progress, ~process_all queueing every scan; slam_log_play.launch); playback:=none starts
     only grid_slam (on the topics, every scan queued) for a bag you play yourself.
     The node is named robot_slam as in mapping.launch (it owns map -> odom): its map is
     /robot_slam/map, its pose /robot_slam/pose, its scan counts /robot_slam/status, which
     rviz/offload_nav.rviz shows (with /scan). -->
<launch>
  <arg name="bag" doc="the bag to map (an absolute path: roslaunch starts nodes in ROS_HOME)"/>
  <arg name="playback" default="node" doc="node: grid_slam reads the bag; rosbag: rosbag play on the topics, paced by the node; none: only grid_slam"/>
  <arg name="rate" default="50.0" doc="playback:=rosbag: playback speed cap (rosbag play -r); the node paces the log below it"/>
  <arg name="method" default="" doc="SLAM back-end: icp, rbpf or graph (the accurate one on real logs); empty: grid_slam's default (config/slam.yaml)"/>
  <arg name="rviz" default="false"/>

  <param name="/use_sim_time" value="true"/>

  <node pkg="offload_nav" type="grid_slam" name="robot_slam" output="screen" required="true">
    <rosparam file="$(find offload_nav)/config/slam.yaml" command="load"/>
    <rosparam file="$(find offload_nav)/config/grid_slam.yaml" command="load"/>
    <param if="$(eval arg('method') != '')" name="method" value="$(arg method)"/>
    <!-- as mapping.launch's robot_slam: maps in ~, probabilities, map -> odom -->
    <param name="private_topics" value="true"/>
    <param name="map_encoding" value="probabilistic"/>
    <param name="publish_tf" value="true"/>
    <param if="$(eval arg('playback') == 'node')" name="bag" value="$(arg bag)"/>
    <!-- on the topics: every scan, in order (the playback waits for the node) -->
    <param unless="$(eval arg('playback') == 'node')" name="process_all" value="true"/>
  </node>

  <!-- ends with the bag (grid_slam keeps the map: save it with rosservice call /robot_slam/save_map) -->
  <include if="$(eval arg('playback') == 'rosbag')" file="$(find offload_nav)/launch/slam_log_play.launch">
    <arg name="bag" value="$(arg bag)"/>
    <arg name="rate" value="$(arg rate)"/>
  </include>

  <node if="$(arg rviz)" pkg="rviz" type="rviz" name="rviz"
        args="-d $(find offload_nav)/rviz/offload_nav.rviz -f map"/>
</launch>
