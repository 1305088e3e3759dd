# State of the emulated robot <-> cloud wireless link (published by cloud_link).
Header header                 # stamp: sim time; frame_id: world
bool up                       # false beyond the access point's range
bool offloading               # scans are being sent to the cloud (offloading requested)
bool cloud_available          # a live cloud SLAM server: cloud_link's ~cloud_server is connected to cloud/scan and answers scans with maps within ~cloud_timeout
float64 distance              # robot to access point, m
float64 distance_to_edge      # m left before the link drops (negative outside the range)
float64 capacity_bps          # channel capacity of thesis eq. 2.4, bit/s (0 when down)
float64 latency_s             # delay of the last message carried (queueing + transmission + base RTT), s
float64 loss_probability      # drop probability of a message at this distance
uint64 bytes_up               # serialized bytes carried robot -> cloud so far (scans)
uint64 bytes_down             # serialized bytes carried cloud -> robot so far (maps)
uint32 messages_dropped       # messages lost so far (loss, link down or queue overflow)
