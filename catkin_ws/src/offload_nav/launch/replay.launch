<!-- Plays a mission recorded with offload_nav.launch record:=true into rviz, with the same config, on the
     bag's own clock (rosbag play publishes /clock; every node here runs on sim time).
       roslaunch offload_nav offload_nav.launch mission:=true record:=true
       roslaunch offload_nav replay.launch bag:=results/demo/mission.bag rate:=2
     rviz:=false just plays it (for your own tools: rostopic, rqt, another rviz). -->
<launch>
  <arg name="bag" default="$(env PWD)/results/demo/mission.bag" doc="the bag (default: where the mission's record:=true writes it)"/>
  <arg name="rate" default="1.0" doc="playback speed (1 = as recorded)"/>
  <arg name="start" default="0.0" doc="start this many seconds into the bag"/>
  <arg name="loop" default="false" doc="play the bag again and again"/>
  <arg name="rviz" default="true"/>
  <arg name="delay" default="3.0" doc="wall seconds before playing, so rviz is up and subscribed when the first (latched) messages come"/>
  <arg name="rviz_config" default="$(find offload_nav)/rviz/offload_nav.rviz" doc="rviz display config"/>
  <arg name="world" default="" doc="the recorded mission's world: rviz's view is fitted to it ('' keeps the config's view)"/>

  <arg name="loop_flag" value="$(eval '--loop' if str(arg('loop')).lower() in ('true', '1') else '')"/>

  <param name="/use_sim_time" value="true"/>
  <!-- the robot model rviz draws (the mission's graph sets it too; a bag holds no parameters) -->
  <param name="robot_description" textfile="$(find offload_nav)/urdf/jackal.urdf"/>

  <node pkg="rosbag" type="play" name="player" output="screen"
        launch-prefix="bash -c 'sleep &quot;$0&quot; &amp;&amp; exec &quot;$@&quot;' $(arg delay)"
        args="--clock -r $(arg rate) -s $(arg start) $(arg loop_flag) $(arg bag)"/>
  <node if="$(arg rviz)" pkg="offload_nav" type="rviz_view" name="rviz"
        args="--config $(arg rviz_config) --world '$(arg world)' -- -f map"/>
</launch>
