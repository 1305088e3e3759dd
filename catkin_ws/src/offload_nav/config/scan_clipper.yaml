# scan_clipper node ~params (launch sets max_range per instance)
# Defaults of offload_nav.core.scan.ClipperConfig; a test checks that this file and the dataclass agree.

# Readings at or beyond this range, m, become +inf; range_max is set to it [> 0.0; <= 100.0]
max_range: 1.2
# Also clip to the robot range of the offload agent's latest scan_plan (offload_nav/ScanPlan), when it is shorter than max_range: the robot's clipper follows the range each step chooses
follow_scan_range: false
# Seconds between repeated warnings about malformed scans [>= 0.1; <= 3600.0]
warn_period: 5.0
