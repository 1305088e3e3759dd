# Learning from an operator's corrections and fine-tuning a policy file (train --feedback / --init; offload_nav.agents.feedback)
# Defaults of offload_nav.agents.feedback.FeedbackConfig; a test checks that this file and the dataclass agree.

# DQN: Q of the operator's action must exceed the others' by this (DQfD's expert margin, 0.8) [>= 0.0; <= 1000000.0]
margin: 0.8
# lambda: weight of the supervised term (DQN's margin loss, PPO's behaviour cloning) added to the RL loss [>= 0.0; <= 1000000.0]
weight: 1.0
# Corrected states per gradient step for the supervised term (all of them when there are fewer) [>= 1; <= 65536]
demo_batch_size: 64
# DQN: share of each TD batch drawn from the corrected steps with a logged reward and next state (kept apart, never overwritten; 0: TD on the agent's own experience only) [>= 0.0; <= 1.0]
demo_replay_fraction: 0.1
# Gradient steps on the corrections alone before the first env step of a fresh run (DQfD's pre-training; 0: none, the default: on a few corrected states alone the network generalises the correction to every state) [>= 0; <= 10000000]
pretrain_steps: 0
# DQN with an initial policy file: epsilon starts here instead of start_e (the file's policy explores little) [>= 0.0; <= 1.0]
fine_tune_start_e: 0.05
# With an initial policy file: weight of a penalty holding the network to the initial policy on the agent's own states (DQN: mean squared difference of Q(s, .) on each TD batch's own transitions; PPO: KL divergence from the initial actor on each minibatch), as RLHF holds a fine-tuned model to its reference: corrections change the policy where they apply, not everywhere (0: no anchor) [>= 0.0; <= 1000000.0]
anchor_weight: 10.0
# States within this distance of a corrected state (the largest difference of any one feature; the state's features lie in [-1, 1]) are not held by the anchor: there the operator's word counts [>= 0.0; <= 10.0]
anchor_radius: 0.1
