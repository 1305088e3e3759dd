<!-- The simulated Jackal and its two clipped scans, headless by default.
     roslaunch offload_nav sim.launch world:=office.yaml real_time_factor:=5 rviz:=true -->
<launch>
  <arg name="world" default="dead_end.yaml" doc="world file: a name in worlds/ or a path (.yaml or .sdf)"/>
  <arg name="start" default="[]" doc="start pose [x, y, yaw] replacing the world's; [] keeps it"/>
  <arg name="real_time_factor" default="1.0" doc="1 real time, >1 faster, 0 as fast as possible"/>
  <arg name="beams" default="720" doc="lidar beams per revolution"/>
  <arg name="local_range" default="1.2" doc="range of the robot's own scan (scan_local), m"/>
  <arg name="cloud_range" default="12.0" doc="range of the scan sent to the cloud (scan_cloud), m"/>
  <arg name="rviz" default="false" doc="start rviz with rviz/offload_nav.rviz"/>
  <arg name="rviz_config" default="$(find offload_nav)/rviz/offload_nav.rviz" doc="rviz display config with rviz:=true"/>
  <arg name="rviz_frame" default="odom" doc="rviz fixed frame (map once a SLAM node publishes map -> odom)"/>

  <param name="/use_sim_time" value="true"/>
  <param name="robot_description" textfile="$(find offload_nav)/urdf/jackal.urdf"/>

  <node pkg="offload_nav" type="jackal_sim" name="jackal_sim" output="screen" required="true">
    <rosparam file="$(find offload_nav)/config/jackal_sim.yaml" command="load"/>
    <param name="world" value="$(arg world)"/>
    <param name="real_time_factor" value="$(arg real_time_factor)"/>
    <param name="beams" value="$(arg beams)"/>
    <rosparam param="start" subst_value="true">$(arg start)</rosparam>
  </node>

  <node pkg="offload_nav" type="scan_clipper" name="scan_clipper_local" output="screen" respawn="true" respawn_delay="1">
    <param name="max_range" value="$(arg local_range)"/>
    <!-- the robot's scan follows the range the offload agent chooses each step (when shorter) -->
    <param name="follow_scan_range" value="true"/>
    <remap from="scan_in" to="scan"/>
    <remap from="scan_out" to="scan_local"/>
  </node>
  <node pkg="offload_nav" type="scan_clipper" name="scan_clipper_cloud" output="screen" respawn="true" respawn_delay="1">
    <param name="max_range" value="$(arg cloud_range)"/>
    <remap from="scan_in" to="scan"/>
    <remap from="scan_out" to="scan_cloud"/>
  </node>

  <!-- rviz on a copy of rviz_config whose view frames the whole world (rviz_view writes it) -->
  <node if="$(arg rviz)" pkg="offload_nav" type="rviz_view" name="rviz"
        args="--config $(arg rviz_config) --world $(arg world) --start '$(arg start)' -- -f $(arg rviz_frame)"/>
</launch>
