"""Which config/*.yaml file mirrors which config dataclass."""
from offload_nav.agents.dqn import DQNConfig
from offload_nav.agents.feedback import FeedbackConfig
from offload_nav.agents.ppo import PPOConfig
from offload_nav.core.scan import ClipperConfig
from offload_nav.nav.costmap import CostmapConfig
from offload_nav.nav.dwa import DWAConfig
from offload_nav.nav.fusion import FusionConfig
from offload_nav.nav.global_planner import PlannerConfig
from offload_nav.nav.navigator import NavigatorConfig
from offload_nav.nav.node_config import NavigatorNodeConfig
from offload_nav.nav.recovery import RecoveryConfig
from offload_nav.net.link_model import LinkConfig
from offload_nav.offload.agent_config import OffloadAgentConfig
from offload_nav.offload.baselines import HeuristicConfig
from offload_nav.offload.costs import CostConfig
from offload_nav.offload.diagnosis import DiagnosisConfig
from offload_nav.offload.env import EnvConfig
from offload_nav.offload.mdp import RewardConfig, StateConfig
from offload_nav.sim.jackal_sim import SimConfig
from offload_nav.slam.grid_slam import SlamConfig
from offload_nav.slam.node_config import GridSlamNodeConfig

CONFIG_FILES = {
    "jackal_sim.yaml": (SimConfig, "jackal_sim node ~params: the pybullet Jackal, its lidar and odometry"),
    "cloud_link.yaml": (LinkConfig, "cloud_link node ~params: the robot <-> cloud wireless link (thesis eq. 2.4); "
                                    "the world's network section gives the access point, range and may override "
                                    "the channel"),
    "map_fusion.yaml": (FusionConfig, "map_fusion node ~params: the fused map /map and its MapFeatures"),
    "slam.yaml": (SlamConfig, "SLAM core parameters shared by robot_slam and cloud_slam (grid_slam ~params); "
                              "MRPT's own options are in config/slam_<method>.ini"),
    "grid_slam.yaml": (GridSlamNodeConfig, "grid_slam node-level ~params (launch sets publish_tf per instance)"),
    "scan_clipper.yaml": (ClipperConfig, "scan_clipper node ~params (launch sets max_range per instance)"),
    "dqn.yaml": (DQNConfig, "DQN / Double DQN hyperparameters of the offloading agent (offload_nav.agents.dqn)"),
    "feedback.yaml": (FeedbackConfig, "Learning from an operator's corrections and fine-tuning a policy file "
                                      "(train --feedback / --init; offload_nav.agents.feedback)"),
    "ppo.yaml": (PPOConfig, "PPO hyperparameters of the offloading agent, for the comparison (offload_nav.agents.ppo)"),
    "navigator.yaml": (NavigatorConfig, "navigator ~params: replanning (the move_base drop-in of offload_nav.nav.navigator)"),
    "navigator_node.yaml": (NavigatorNodeConfig, "navigator node-level ~params: frames, tf, markers"),
    "costmap.yaml": (CostmapConfig, "navigator ~params: the costmap (costmap_2d's inflation of the Jackal footprint)"),
    "global_planner.yaml": (PlannerConfig, "navigator ~params: the global planner (navfn-like Dijkstra potential)"),
    "dwa.yaml": (DWAConfig, "navigator ~params: the DWA local planner (dwa_local_planner's names, Jackal values)"),
    "offload_env.yaml": (EnvConfig, "OffloadNavEnv options: the fast ROS-free training env (offload_nav.offload.env)"),
    "reward.yaml": (RewardConfig, "Offloading reward weights (thesis eq. 2.6); priority presets override them"),
    "state.yaml": (StateConfig, "Normalisations of the offloading state (offload_nav.offload.mdp)"),
    "costs.yaml": (CostConfig, "Energy model and temperature throttling of the cost accounting (offload_nav.offload.costs)"),
    "heuristic.yaml": (HeuristicConfig, "The thesis' heuristic offloading policy (also the DQN warm start)"),
    "offload_agent.yaml": (OffloadAgentConfig, "offload_agent node ~params"),
    "recovery.yaml": (RecoveryConfig, "navigator ~params: stuck detection and recovery behaviours"),
    "diagnosis.yaml": (DiagnosisConfig, "evaluate --diagnosis: thresholds of each episode's reason "
                                        "(offload_nav.offload.diagnosis)"),
}
