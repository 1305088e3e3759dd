"""The offloading MDP and what composes the subsystems in-process: state, reward, costs, episode
accounting, baselines and the training env (the twin of the launch files)."""
