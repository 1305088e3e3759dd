# One offloading decision's scan plan (published latched on scan_plan by offload_agent): which range the
# robot maps on board and whether, and at which range, the step's scan goes to the cloud. One message, so
# the robot's clipper and cloud_link never apply one decision's range with another decision's routing.
Header header                 # stamp: sim time of the decision
float32 robot_range           # m: the robot's clipper (follow_scan_range) limits scan_local to this range
bool offload                  # true: cloud_link carries the scans to the cloud SLAM until the next plan
float32 cloud_range           # m: cloud_link clips the offloaded scans to this range (ignored unless offload)
