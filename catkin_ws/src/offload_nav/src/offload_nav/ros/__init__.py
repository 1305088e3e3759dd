"""The ROS adapters: what the nodes and NavigationEnvROS share at the edge of the graph (message <->
numpy conversions, numpy wire formats, the live offloading state and graph counters, the scan plan on
the graph, the node start-up) and :class:`offload_nav.ros.ros_env.NavigationEnvROS`. Only nodes/ and
cli/ import them; the ROS-free subsystems never do."""
