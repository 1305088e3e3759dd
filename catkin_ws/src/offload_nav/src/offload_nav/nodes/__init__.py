"""The ROS nodes, one module each (``<name>_node.py``, started by ``scripts/<name>``): thin shells over
the ROS-free subsystems and the adapters in :mod:`offload_nav.ros`."""
