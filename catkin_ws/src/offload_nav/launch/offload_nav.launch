<!-- The full system: simulator, range clippers, robot and cloud SLAM, the cloud link, the fused map,
     the navigator (move_base drop-in) and the offload agent running a policy. Headless by default.
       roslaunch offload_nav offload_nav.launch world:=dead_end.yaml policy:=offload_ddqn.pt rviz:=true
     then give a goal with rviz's 2D Nav Goal, or mission:=true to send the world's goal and report.
     agent:=false leaves scan_plan to someone else (NavigationEnvROS, evaluate with the ros option).
     record:=true records the mission to out_dir/mission.bag; roslaunch offload_nav replay.launch plays it. -->
<launch>
  <arg name="cloud_slam" default="true" doc="run cloud_slam here; false when it runs on a server"/>
  <arg name="world" default="dead_end.yaml" doc="world file: a name in worlds/ or a path (.yaml or .sdf)"/>
  <arg name="policy" default="offload_ddqn.pt" doc="all-robot, all-cloud, oracle, heuristic or a policy file (models/)"/>
  <arg name="goal" default="[]" doc="mission goal [x, y] in the world frame; [] = the world's goal"/>
  <arg name="rviz" default="false"/>
  <arg name="rviz_config" default="$(find offload_nav)/rviz/offload_nav.rviz" doc="rviz display config with rviz:=true"/>
  <arg name="real_time_factor" default="1.0"/>
  <arg name="agent" default="true" doc="run the offload agent"/>
  <arg name="mission" default="false" doc="send the goal, wait for the result, print and write the report, then stop"/>
  <arg name="mission_timeout" default="240.0" doc="sim seconds"/>
  <arg name="out_dir" default="$(env PWD)/results/demo" doc="where the mission writes its report and map"/>
  <arg name="ns" default="/" doc="namespace of this robot's graph (topics are relative)"/>
  <arg name="operator_marker" default="$(arg rviz)" doc="the operator's menu in rviz: an interactive marker on the robot that overrides the agent (force cloud / robot, release); on with rviz"/>
  <arg name="record" default="false" doc="record the mission's topics to out_dir/mission.bag (replay.launch plays it)"/>
  <arg name="record_topics" doc="what record:=true records (names relative to ns)"
       default="scan scan_local scan_cloud cloud/scan odom ground_truth/odom /tf /tf_static map robot_slam/map cloud_map map_features navigator/global_plan navigator/local_plan navigator/status navigator/current_goal move_base/goal move_base/result move_base_simple/goal cmd_vel scan_plan offload_agent/decision offload_agent/markers link_state jackal_sim/world_markers collision"/>

  <group ns="$(arg ns)">
    <include file="$(find offload_nav)/launch/navigation.launch">
      <arg name="world" value="$(arg world)"/>
      <arg name="real_time_factor" value="$(arg real_time_factor)"/>
      <arg name="link" value="auto"/>
      <arg name="rviz" value="$(arg rviz)"/>
      <arg name="rviz_config" value="$(arg rviz_config)"/>
      <arg name="cloud_slam" value="$(arg cloud_slam)"/>
    </include>

    <!-- respawned if it dies: it picks the goal up from navigator/current_goal (latched) and the offloading
         state from link_state -->
    <node if="$(arg agent)" pkg="offload_nav" type="offload_agent" name="offload_agent" output="screen"
          respawn="true" respawn_delay="1">
      <rosparam file="$(find offload_nav)/config/offload_agent.yaml" command="load"/>
      <param name="policy" value="$(arg policy)"/>
      <param name="world" value="$(arg world)"/>
    </node>

    <!-- the operator's menu on the robot in rviz: it calls offload_agent/set_operator -->
    <group if="$(arg agent)">
      <node if="$(arg operator_marker)" pkg="offload_nav" type="operator_marker" name="operator_marker" output="screen"/>
    </group>

    <node if="$(arg mission)" pkg="offload_nav" type="mission" name="mission" output="screen" required="true">
      <param name="world" value="$(arg world)"/>
      <rosparam param="goal" subst_value="true">$(arg goal)</rosparam>
      <param name="policy" value="$(arg policy)"/>
      <param name="timeout" value="$(arg mission_timeout)"/>
      <param name="out_dir" value="$(arg out_dir)"/>
    </node>

    <!-- rosbag writes mission.bag.active and renames it to mission.bag when it is stopped (the mission's
         end stops the launch); it does not make the folder, the prefix does -->
    <node if="$(arg record)" pkg="rosbag" type="record" name="recorder" output="screen"
          launch-prefix="bash -c 'mkdir -p &quot;$1&quot; &amp;&amp; shift &amp;&amp; exec &quot;$@&quot;' record $(arg out_dir)"
          args="--lz4 -O $(arg out_dir)/mission.bag $(arg record_topics)"/>
  </group>
</launch>
