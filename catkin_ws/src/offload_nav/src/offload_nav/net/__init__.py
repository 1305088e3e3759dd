"""The emulated wireless link between the robot and the cloud: eq. 2.4's channel, message delivery and
the forwarding rules shared by the training env and the ``cloud_link`` node."""
