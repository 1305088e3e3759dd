"""Navigation: map fusion, costmap, global planner, DWA, recovery and the navigator that composes them
(the ``navigator`` and ``map_fusion`` nodes' core)."""
