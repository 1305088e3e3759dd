# evaluate --diagnosis: thresholds of each episode's reason (offload_nav.offload.diagnosis)
# Defaults of offload_nav.offload.diagnosis.DiagnosisConfig; a test checks that this file and the dataclass agree.

# stuck: seconds the robot stayed within still_distance of one spot [> 0.0; <= 1000000.0]
still_time: 15.0
# stuck: metres the robot must leave a spot by within still_time [> 0.0; <= 100.0]
still_distance: 0.25
# lost_localisation: metres between the SLAM pose and the true pose at any step [> 0.0; <= 1000.0]
localisation_error: 1.0
# known_dead_end: total rise of the goal's plan distance, cost-weighted m, over consecutive steps that each drove away from the goal on the map held at the step's start [> 0.0; <= 1000.0]
dead_end_rise: 2.0
# known_dead_end: a step counts when it raised that distance by more than this, m (less is the local planner's wiggle) [>= 0.0; <= 100.0]
step_rise: 0.05
# slow: a success taking over this times the reference time (the hindsight plan's length, start to goal on the last fused map, at the DWA's max_vel_x) [>= 1.0; <= 100.0]
slow_factor: 1.5
