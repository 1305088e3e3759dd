# One decision of the offload agent (published by offload_agent on ~decision).
Header header                 # stamp: sim time of the decision; frame_id: map
uint8 ROBOT=0                 # robot computation: the robot's scan (1.2 m), robot SLAM, fused with past cloud maps
uint8 CLOUD=1                 # query the cloud: the scan (12 m) goes over the link to cloud_slam
uint8 action                  # where this step's scan is processed: ROBOT or CLOUD
float32 scan_range            # m, the range of the scan processed this step (published on scan_range too)
int16 choice                  # the policy's action: an index into the agent's ranges; -1: a range of its own (oracle-range)
string choice_name            # "robot", "cloud", or e.g. "cloud 4 m"
string policy                 # policy name (baseline) or file stem
string[] state_names          # offload_nav.mdp.STATE_NAMES
float32[] state               # the state vector the decision was made on
float32[] scores              # Q-values (DQN) or probabilities (PPO) per action; empty for rule-based policies
string reason                 # a short human-readable explanation
float64 inference_ms          # wall time of the policy's decision
