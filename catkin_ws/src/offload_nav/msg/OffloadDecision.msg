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
string reason                 # a short human-readable explanation ("operator: ..." while an operator override holds)
float64 inference_ms          # wall time of the policy's decision
float32 margin                # the policy's score margin: its choice's score minus the best other one's; NaN for rule-based policies
string[] top_features         # the state features that pushed the policy's choice most (STATE_NAMES; gradient x input)
float32[] top_values          # their values in the state vector
float32[] top_attributions    # their attributions (gradient x input of the chosen score); NaN for a rule's features
bool operator_override        # an operator override decided this step (action is the operator's)
int16 policy_choice           # what the policy chose (an action index; -1: a range of its own); equals choice unless overridden or forced by a fault
