<!-- grid_slam on a recorded log: a bag made by log2bag (scan, /tf odom -> base_link, /tf_static, /clock)
     played on sim time.
       rosrun offload_nav log2bag aces.clf.bz2 /tmp/aces.bag
       roslaunch offload_nav slam_log.launch bag:=/tmp/aces.bag rate:=2 rviz:=true
     The node is named robot_slam as in mapping.launch (it owns map -> odom): its map is
     /robot_slam/map, its pose /robot_slam/pose, which rviz/offload_nav.rviz shows (with /scan). -->
<launch>
  <arg name="bag" doc="the bag to play (an absolute path: roslaunch starts nodes in ~/.ros)"/>
  <arg name="rate" default="1.0" doc="playback speed factor (rosbag play -r)"/>
  <arg name="method" default="" doc="SLAM back-end: icp, rbpf or graph (the accurate one on real logs); empty: grid_slam's default (config/slam.yaml)"/>
  <arg name="rviz" default="false"/>
  <arg name="play" default="true" doc="false: only grid_slam; play the bag yourself (the graph test does)"/>

  <param name="/use_sim_time" value="true"/>

  <node pkg="offload_nav" type="grid_slam" name="robot_slam" output="screen" required="true">
    <rosparam file="$(find offload_nav)/config/slam.yaml" command="load"/>
    <rosparam file="$(find offload_nav)/config/grid_slam.yaml" command="load"/>
    <param if="$(eval arg('method') != '')" name="method" value="$(arg method)"/>
    <param name="publish_tf" value="true"/>
  </node>

  <!-- waits until grid_slam has subscribed to every topic of the bag, so it gets the first scan; ends
       with the bag (grid_slam keeps the map: save it with rosservice call /robot_slam/save_map) -->
  <node if="$(arg play)" pkg="rosbag" type="play" name="play" output="screen"
        args="--clock --wait-for-subscribers -r $(arg rate) $(arg bag)"/>

  <node if="$(arg rviz)" pkg="rviz" type="rviz" name="rviz"
        args="-d $(find offload_nav)/rviz/offload_nav.rviz -f map"/>
</launch>
