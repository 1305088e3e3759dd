<!-- Simulator + both SLAM instances + the emulated cloud link + the fused map, headless by default.
     roslaunch offload_nav mapping.launch world:=dead_end.yaml link:=on rviz:=true -->
<launch>
  <arg name="world" default="dead_end.yaml" doc="world file: a name in worlds/ or a path (.yaml or .sdf)"/>
  <arg name="start" default="[]" doc="start pose [x, y, yaw] replacing the world's"/>
  <arg name="real_time_factor" default="1.0"/>
  <arg name="link" default="auto" doc="cloud link: auto (follow scan_plan, or offload_request from older clients), on, off"/>
  <arg name="slam_method" default="icp" doc="icp (scan-to-map ICP, fast), rbpf (gmapping-like particle filter) or graph (pose graph with loop closures)"/>
  <arg name="cloud_slam_method" default="$(arg slam_method)" doc="cloud_slam's back-end (icp, rbpf, graph); default: slam_method"/>
  <arg name="rviz" default="false"/>
  <arg name="rviz_config" default="$(find offload_nav)/rviz/offload_nav.rviz" doc="rviz display config with rviz:=true"/>
  <arg name="cloud_slam" default="true" doc="run cloud_slam here; false when it runs on another host"/>

  <include file="$(find offload_nav)/launch/sim.launch">
    <arg name="world" value="$(arg world)"/>
    <arg name="start" value="$(arg start)"/>
    <arg name="real_time_factor" value="$(arg real_time_factor)"/>
    <arg name="rviz" value="$(arg rviz)"/>
    <arg name="rviz_config" value="$(arg rviz_config)"/>
    <arg name="rviz_frame" value="map"/>
  </include>

  <!-- On the robot: 1.2 m scans; owns map -> odom. -->
  <node pkg="offload_nav" type="grid_slam" name="robot_slam" output="screen">
    <rosparam file="$(find offload_nav)/config/slam.yaml" command="load"/>
    <rosparam file="$(find offload_nav)/config/grid_slam.yaml" command="load"/>
    <!-- the offloading graph's: maps in ~ (robot_slam/map), probabilities for map_fusion -->
    <param name="private_topics" value="true"/>
    <param name="map_encoding" value="probabilistic"/>
    <param name="method" value="$(arg slam_method)"/>
    <param name="publish_tf" value="true"/>
    <remap from="scan" to="scan_local"/>
  </node>

  <!-- In the cloud: 12 m scans that crossed the link (cloud/scan). -->
  <!-- the cloud server: respawned if it dies (the robot keeps navigating on its own map meanwhile) -->
  <node if="$(arg cloud_slam)" pkg="offload_nav" type="grid_slam" name="cloud_slam" output="screen"
        respawn="true" respawn_delay="2">
    <rosparam file="$(find offload_nav)/config/slam.yaml" command="load"/>
    <rosparam file="$(find offload_nav)/config/grid_slam.yaml" command="load"/>
    <!-- the offloading graph's: maps in ~ (robot_slam/map), probabilities for map_fusion -->
    <param name="private_topics" value="true"/>
    <param name="map_encoding" value="probabilistic"/>
    <param name="method" value="$(arg cloud_slam_method)"/>
    <param name="publish_tf" value="false"/>
    <remap from="scan" to="cloud/scan"/>
  </node>

  <!-- cloud_link, map_fusion: respawned if they die (counters and the held maps restart); robot_slam is not:
       a new map would start from scratch, and without its map -> odom the navigator stops the robot -->
  <node pkg="offload_nav" type="cloud_link" name="cloud_link" output="screen" respawn="true" respawn_delay="1">
    <rosparam file="$(find offload_nav)/config/cloud_link.yaml" command="load"/>
    <param name="world" value="$(arg world)"/>
    <param name="force" value="$(arg link)"/>
  </node>

  <node pkg="offload_nav" type="map_fusion" name="map_fusion" output="screen" respawn="true" respawn_delay="1">
    <rosparam file="$(find offload_nav)/config/map_fusion.yaml" command="load"/>
    <remap from="robot_map" to="robot_slam/map"/>
    <remap from="cloud_map" to="cloud_map"/>
  </node>
</launch>
