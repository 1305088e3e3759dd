<!-- Simulator + SLAM + cloud link + fused map + the navigator (a move_base drop-in), headless by default.
     roslaunch offload_nav navigation.launch world:=dead_end.yaml link:=on rviz:=true
     then send goals with rviz's "2D Nav Goal" (move_base_simple/goal) or an actionlib client of move_base. -->
<launch>
  <arg name="cloud_slam" default="true" doc="run cloud_slam here; false when it runs on a server"/>
  <arg name="world" default="dead_end.yaml" doc="world file: a name in worlds/ or a path (.yaml or .sdf)"/>
  <arg name="start" default="[]" doc="start pose [x, y, yaw] replacing the world's"/>
  <arg name="real_time_factor" default="1.0"/>
  <arg name="link" default="auto" doc="cloud link: auto (follow the agent's scan_plan), on (12 m scans reach the map), off (1.2 m only)"/>
  <arg name="slam_method" default="icp"/>
  <arg name="max_vel_x" default="0.5" doc="navigator speed limit, m/s (Jackal: 0.5 .. 2.0)"/>
  <arg name="rviz" default="false"/>
  <arg name="rviz_config" default="$(find offload_nav)/rviz/offload_nav.rviz" doc="rviz display config with rviz:=true"/>

  <include file="$(find offload_nav)/launch/mapping.launch">
    <arg name="world" value="$(arg world)"/>
    <arg name="start" value="$(arg start)"/>
    <arg name="real_time_factor" value="$(arg real_time_factor)"/>
    <arg name="link" value="$(arg link)"/>
    <arg name="slam_method" value="$(arg slam_method)"/>
    <arg name="rviz" value="$(arg rviz)"/>
    <arg name="rviz_config" value="$(arg rviz_config)"/>
    <arg name="cloud_slam" value="$(arg cloud_slam)"/>
  </include>

  <!-- respawned if it dies: the robot stops on jackal_sim's cmd_vel_timeout meanwhile, and the mission (an
       action client) re-sends its goal when the new move_base server comes up -->
  <node pkg="offload_nav" type="navigator" name="navigator" output="screen" respawn="true" respawn_delay="1">
    <rosparam file="$(find offload_nav)/config/navigator.yaml" command="load"/>
    <rosparam file="$(find offload_nav)/config/navigator_node.yaml" command="load"/>
    <rosparam file="$(find offload_nav)/config/costmap.yaml" command="load"/>
    <rosparam file="$(find offload_nav)/config/global_planner.yaml" command="load"/>
    <rosparam file="$(find offload_nav)/config/dwa.yaml" command="load"/>
    <rosparam file="$(find offload_nav)/config/recovery.yaml" command="load"/>
    <param name="max_vel_x" value="$(arg max_vel_x)"/>
    <param name="max_vel_trans" value="$(arg max_vel_x)"/>
  </node>
</launch>
