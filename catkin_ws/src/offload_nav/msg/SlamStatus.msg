# grid_slam's scan accounting (latched ~status): every scan that reached the node's topic is processed,
# skipped or dropped, so a map never silently misses part of a log.
Header header                 # stamp: the last processed scan's
uint64 processed              # scans in the map
uint64 skipped                # scans that never reached the callback: the node was busy and kept the newest (gaps in header.seq)
uint64 dropped                # scans refused: malformed, no odometry tf at their stamp, the core refused them
bool process_all              # every scan is queued and processed in order (none skipped while it holds)
string reason                 # why scans were skipped or dropped last ('' when none were)
