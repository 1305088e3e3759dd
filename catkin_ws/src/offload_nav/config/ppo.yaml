# PPO hyperparameters of the offloading agent, for the comparison (offload_nav.agents.ppo)
# Defaults of offload_nav.agents.ppo.PPOConfig; a test checks that this file and the dataclass agree.

# Adam learning rate (actor and critic) [> 0.0; <= 1.0]
learning_rate: 0.001
# Env steps per rollout (between updates) [>= 2; <= 10000000]
n_steps: 512
# Minibatch size (<= n_steps) [>= 1; <= 10000000]
batch_size: 64
# Passes over each rollout [>= 1; <= 1000]
n_epochs: 10
# Discount factor [>= 0.0; <= 1.0]
gamma: 0.99
# GAE lambda (1: Monte-Carlo advantages, 0: one-step TD) [>= 0.0; <= 1.0]
gae_lambda: 0.95
# PPO ratio clipping epsilon [> 0.0; <= 1.0]
clip_range: 0.2
# Entropy bonus coefficient [>= 0.0; <= 10.0]
ent_coef: 0.0
# Value loss coefficient [>= 0.0; <= 100.0]
vf_coef: 0.5
# Clip the gradient's global L2 norm to this (0: no clipping) [>= 0.0; <= 1000000.0]
max_grad_norm: 0.5
# Stop an update's epochs once a minibatch's approximate KL to the rollout policy exceeds 1.5 * target_kl, as SB3 (0: off, SB3's default) [>= 0.0; <= 10.0]
target_kl: 0.01
# Normalize the advantages of each minibatch to mean 0, std 1
normalize_advantage: true
# Widths of the actor's ReLU hidden layers
actor_hidden: [64, 32]
# Widths of the critic's ReLU hidden layers
critic_hidden: [64, 32]
# Seed of the network initialisation, action sampling, minibatches and env resets [>= 0; <= 2147483647]
seed: 0
# With a checkpoint_dir: write a checkpoint at the first episode end after this many steps since the last one (a kill loses at most this much work) [>= 1]
checkpoint_interval: 500
