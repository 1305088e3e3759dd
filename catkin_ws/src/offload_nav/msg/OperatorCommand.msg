# An operator's override of the offloading decision (offload_agent subscribes to ~operator; the service
# ~set_operator takes the same fields and answers). A bad command is refused and changes nothing.
string action                 # "robot" (the robot's own scan on board), "cloud" (the longest range, offloaded) or "release" (back to the policy)
float32 duration              # s of sim time the override holds; 0: until released (ignored for release)
string reason                 # free text: why (shown in the decisions' reason and written to the corrections log)
