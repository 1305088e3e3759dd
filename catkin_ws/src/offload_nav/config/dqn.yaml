# DQN / Double DQN hyperparameters of the offloading agent (offload_nav.agents.dqn)
# Defaults of offload_nav.agents.dqn.DQNConfig; a test checks that this file and the dataclass agree.

# Adam learning rate [> 0.0; <= 1.0]
learning_rate: 0.0005
# Discount factor [>= 0.0; <= 1.0]
gamma: 0.99
# Replay buffer capacity, transitions (the oldest are overwritten) [>= 1; <= 100000000]
buffer_size: 50000
# Transitions per gradient step [>= 1; <= 65536]
batch_size: 64
# Learning starts once the buffer holds this many transitions (warm-start ones count) [>= 1]
learning_starts: 1000
# Env steps per gradient step [>= 1]
train_frequency: 1
# Soft target update rate: target <- tau * online + (1 - tau) * target (1 = hard copy) [> 0.0; <= 1.0]
tau: 0.005
# Env steps between target updates [>= 1]
target_update_interval: 1
# Fraction of total_steps over which epsilon falls from start_e to end_e [>= 0.0; <= 1.0]
exploration_fraction: 0.5
# Initial exploration rate epsilon [>= 0.0; <= 1.0]
start_e: 1.0
# Final exploration rate epsilon (0: greedy at the end of training) [>= 0.0; <= 1.0]
end_e: 0.0
# Widths of the Q-network's ReLU hidden layers
hidden: [64, 64]
# Double DQN target (online net selects, target net evaluates); false: the DQN max target
double: true
# Huber (smooth L1, delta 1) TD loss; false: squared error
huber: true
# Clip the gradient's global L2 norm to this (0: no clipping) [>= 0.0; <= 1000000.0]
max_grad_norm: 10.0
# Episodes of the warm-start policy (when one is given) put in the buffer before learning [>= 0; <= 100000]
warm_start_episodes: 5
# Seed of the network initialisation, exploration, sampling and env resets [>= 0; <= 2147483647]
seed: 0
# With a checkpoint_dir: write a checkpoint at the first episode end after this many steps since the last one (a kill loses at most this much work) [>= 1]
checkpoint_interval: 500
