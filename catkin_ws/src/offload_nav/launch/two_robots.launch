<!-- Two robots in namespaces robot1/ and robot2/ sharing one cloud SLAM server, headless by default.
     Each namespace runs mapping.launch's robot side (simulator, clippers, robot_slam, cloud_link,
     map_fusion) with its frames prefixed (robot1/map, robot1/odom, robot1/base_link, ...); robot1's
     jackal_sim owns /clock, robot2's follows it. One grid_slam, /cloud_slam, keeps a SLAM instance per
     robot: it reads <robot>/cloud/scan and answers on <robot>/cloud_slam/map (+ pose, reset, ...), where
     each robot's cloud_link listens. The two simulators are separate worlds: the robots do not see
     each other. rviz:=true shows both in the world frame.
       roslaunch offload_nav two_robots.launch link:=on rviz:=true -->
<launch>
  <arg name="world" default="dead_end.yaml" doc="world file of both robots (a name in worlds/ or a path)"/>
  <arg name="robot1_start" default="[]" doc="robot1's start [x, y, yaw]; [] = the world's"/>
  <arg name="robot2_start" default="[14.5, 7.0, 1.5708]" doc="robot2's start [x, y, yaw] (default: inside the dead end's enclosure, facing north)"/>
  <arg name="real_time_factor" default="1.0" doc="set on robot1's simulator (robot2 follows its /clock)"/>
  <arg name="link" default="auto" doc="both cloud links: auto (follow each robot's scan_plan), on, off"/>
  <arg name="slam_method" default="icp"/>
  <arg name="cloud_slam_method" default="$(arg slam_method)" doc="cloud_slam's back-end (icp, rbpf, graph); default: slam_method"/>
  <arg name="beams" default="720"/>
  <arg name="rviz" default="false"/>
  <arg name="rviz_config" default="$(find offload_nav)/rviz/two_robots.rviz" doc="rviz display config with rviz:=true"/>

  <group ns="robot1">
    <include file="$(find offload_nav)/launch/mapping.launch">
      <arg name="world" value="$(arg world)"/>
      <arg name="start" value="$(arg robot1_start)"/>
      <arg name="real_time_factor" value="$(arg real_time_factor)"/>
      <arg name="link" value="$(arg link)"/>
      <arg name="slam_method" value="$(arg slam_method)"/>
      <arg name="cloud_slam" value="false"/>
    </include>
    <param name="jackal_sim/beams" value="$(arg beams)"/>
    <param name="jackal_sim/frame_prefix" value="robot1/"/>
    <param name="robot_slam/map_frame" value="robot1/map"/>
    <param name="robot_slam/odom_frame" value="robot1/odom"/>
    <param name="robot_slam/base_frame" value="robot1/base_link"/>
    <param name="map_fusion/map_frame" value="robot1/map"/>
    <param name="map_fusion/base_frame" value="robot1/base_link"/>
    <param name="cloud_link/cloud_server" value="/cloud_slam"/>
  </group>

  <group ns="robot2">
    <include file="$(find offload_nav)/launch/mapping.launch">
      <arg name="world" value="$(arg world)"/>
      <arg name="start" value="$(arg robot2_start)"/>
      <arg name="link" value="$(arg link)"/>
      <arg name="slam_method" value="$(arg slam_method)"/>
      <arg name="cloud_slam" value="false"/>
    </include>
    <param name="jackal_sim/beams" value="$(arg beams)"/>
    <param name="jackal_sim/publish_clock" value="false"/>
    <param name="jackal_sim/frame_prefix" value="robot2/"/>
    <param name="robot_slam/map_frame" value="robot2/map"/>
    <param name="robot_slam/odom_frame" value="robot2/odom"/>
    <param name="robot_slam/base_frame" value="robot2/base_link"/>
    <param name="map_fusion/map_frame" value="robot2/map"/>
    <param name="map_fusion/base_frame" value="robot2/base_link"/>
    <param name="cloud_link/cloud_server" value="/cloud_slam"/>
  </group>

  <!-- The one cloud server of both robots: respawned if it dies (the robots map on their own meanwhile). -->
  <node pkg="offload_nav" type="grid_slam" name="cloud_slam" output="screen" respawn="true" respawn_delay="2">
    <rosparam file="$(find offload_nav)/config/slam.yaml" command="load"/>
    <rosparam file="$(find offload_nav)/config/grid_slam.yaml" command="load"/>
    <param name="method" value="$(arg cloud_slam_method)"/>
    <!-- each client's map in <client>/cloud_slam/, probabilities for map_fusion; robot_slam owns map -> odom -->
    <param name="map_encoding" value="probabilistic"/>
    <param name="publish_tf" value="false"/>
    <rosparam param="clients">[robot1, robot2]</rosparam>
  </node>

  <!-- rviz on a copy of rviz_config whose view frames the whole world (rviz_view writes it) -->
  <node if="$(arg rviz)" pkg="offload_nav" type="rviz_view" name="rviz"
        args="--config $(arg rviz_config) --world $(arg world) -- -f world"/>
</launch>
