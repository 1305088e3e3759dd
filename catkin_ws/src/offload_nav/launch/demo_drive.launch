<!-- The foundation demo: the simulator headless with a scripted drive; ends with a report. -->
<launch>
  <arg name="world" default="dead_end.yaml" doc="world file: a name in worlds/ or a path (.yaml or .sdf)"/>
  <arg name="duration" default="30.0" doc="simulated seconds to drive"/>
  <arg name="real_time_factor" default="4.0"/>
  <arg name="rviz" default="false"/>
  <include file="$(find offload_nav)/launch/sim.launch">
    <arg name="world" value="$(arg world)"/>
    <arg name="real_time_factor" value="$(arg real_time_factor)"/>
    <arg name="rviz" value="$(arg rviz)"/>
  </include>
  <node pkg="offload_nav" type="demo_drive" name="demo_drive" output="screen" required="true">
    <param name="duration" value="$(arg duration)"/>
  </node>
</launch>
