# A contact between the robot's chassis and the world, published on each new contact.
Header header                 # stamp: sim time of the contact; frame_id: world
geometry_msgs/Point position  # contact point on the chassis, world frame
uint32 count                  # collisions so far in this episode (including this one)
