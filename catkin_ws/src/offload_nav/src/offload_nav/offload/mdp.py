"""The offloading MDP of the thesis (sections 2.3-2.4, 3.4): state, actions, reward.

One function builds the state (:func:`build_state`) and one computes the reward
(:func:`compute_reward`); the ROS-free training env and the ROS offload node both call them, so what
is trained is what runs. Costs per step are in :mod:`offload_nav.offload.costs`.

State (each feature in a bounded range; ``STATE_NAMES`` gives the order):

======================  =====================================================================  ==========
name                    definition                                                             range
======================  =====================================================================  ==========
``s1_front_range``      nearest return in the front 60 degrees of the scan the robot processed  [0, 1]
                        this step (1.2 m robot scan or 12 m cloud scan), / ``max_laser_range``;
                        no return counts as the processed scan's range
``s2_speed``            forward speed / ``max_speed`` (negative when backing off)              [-1, 1]
``s3_temperature``      (T - T_opt) / ``temperature_scale``, T at the robot                    [-1, 1]
``s4_goal_distance``    distance to goal / ``goal_distance_scale`` (the thesis divides by the   [0, 1]
                        maximum velocity, a time; a length scale keeps it in [0, 1])
``s5_goal_angle``       bearing of the goal in the robot frame / pi                            [-1, 1]
``s6_network_edge``     distance to the network edge / network range (negative outside)        [-1, 1]
``known_fraction_near`` fraction of known fused-map cells within ``feature_radius``            [0, 1]
``information_gain``    m^2 of fused map newly known this step / ``gain_scale``                [0, 1]
``cloud_staleness``     dt_cloud = t - tau_cloud (stamp of the last cloud map merged) /         [0, 1]
                        ``staleness_scale``; 1 before any cloud result
======================  =====================================================================  ==========

Actions: 0 = robot computation (1.2 m scan, robot SLAM, fused with past cloud results);
1 = query the cloud (the 12 m scan goes over the link to cloud SLAM; robot SLAM keeps running for
safety, as in the thesis). Offloading while the link is down costs the attempt and yields nothing.
These are the thesis' two ranges; with the env's ``ranges`` each action is a scan range instead
(:mod:`offload_nav.offload.actions`), and the computation term below follows the range processed.

Reward (eq. 2.6 and the list above it)::

    R = - w_collision * collided
        + w_distance * (d_goal_before - d_goal_after)            # the distance gain, negative if receding
        - w_time * dt                                            # time per step
        - w_compute * scan_computation / (beams * max_laser_range)  # computation this step
        - w_cloud_query * offloaded                              # the cost of a query (attempt)
        - w_stale * [cloud map stale: dt_cloud > stale_after, or the robot left the area it covered]
        + k1 * gain_m2 / max(|T - T_opt|, temperature_floor) * r_ij    # offload benefit x temperature
        + w_goal * reached

where the offload benefit counts only the fused-map gain on steps when a cloud result arrived and
``r_ij`` is eq. 2.4's capacity at the robot, normalised by the capacity at the access point (0 when
the link is down). The thesis divides by ``|T - T_opt|``, which is infinite at the optimum; the
division is guarded by ``temperature_floor``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from offload_nav.core.geometry import wrap_angle
from offload_nav.core.params import param, validate

ROBOT, CLOUD = 0, 1
STATE_NAMES = ("s1_front_range", "s2_speed", "s3_temperature", "s4_goal_distance", "s5_goal_angle",
               "s6_network_edge", "known_fraction_near", "information_gain", "cloud_staleness")
STATE_SIZE = len(STATE_NAMES)
STATE_LOW = np.array([0.0, -1.0, -1.0, 0.0, -1.0, -1.0, 0.0, 0.0, 0.0], dtype=np.float32)
STATE_HIGH = np.ones(STATE_SIZE, dtype=np.float32)


@dataclass
class StateConfig:
    """Normalisations of the offloading state (see the module docstring)."""
    max_laser_range: float = param(12.0, "s1 divisor: the lidar's maximum range, m", lo=0.1, hi=100.0)
    front_half_angle_deg: float = param(30.0, "s1 and the oracle's true front range: half width of the front "
                                        "sector, degrees (60 in all)",
                                        lo=1.0, hi=180.0)
    max_speed: float = param(2.0, "s2 divisor: the base's maximum speed, m/s", lo=0.01, hi=20.0)
    temperature_scale: float = param(25.0, "s3 divisor: degrees C from T_opt that map to +-1", lo=0.1, hi=1000.0)
    goal_distance_scale: float = param(25.0, "s4 divisor: distances to the goal at or beyond it map to 1, m",
                                       lo=0.1, hi=10000.0)
    gain_scale: float = param(10.0, "information_gain divisor: m^2 newly known in one step that map to 1",
                              lo=0.01, hi=1.0e6)
    staleness_scale: float = param(30.0, "cloud_staleness divisor: s since the last cloud map that map to 1",
                                   lo=0.1, hi=1.0e6)
    feature_radius: float = param(3.0, "known_fraction_near radius, m (map_fusion's feature_radius)",
                                  lo=0.05, hi=100.0)

    def __post_init__(self):
        validate(self, "StateConfig")


@dataclass
class StateInputs:
    """The raw quantities the state is made of, as the env or the ROS node measure them."""
    front_range: float          # m, nearest return in the front sector of the processed scan (inf: none)
    scan_range: float           # m, range of the scan processed this step (1.2 or 12)
    speed: float                # m/s, forward
    temperature: float          # deg C at the robot
    optimal_temperature: float  # deg C
    goal_distance: float        # m
    goal_angle: float           # rad, bearing of the goal in the robot frame
    distance_to_edge: float     # m, network range - distance to the access point
    network_range: float        # m
    known_fraction_near: float  # 0..1
    information_gain_m2: float  # m^2 newly known in the fused map this step
    cloud_staleness: float      # s since the stamp of the last cloud map merged (inf: none)


def _clip(v: float, lo: float, hi: float) -> float:
    if math.isnan(v):
        return lo
    return min(hi, max(lo, v))


def build_state(x: StateInputs, config: StateConfig = StateConfig()) -> np.ndarray:
    """The state vector (float32, ``STATE_NAMES`` order, within ``STATE_LOW``..``STATE_HIGH``)."""
    c = config
    front = x.front_range if math.isfinite(x.front_range) else x.scan_range
    front = min(front, x.scan_range)
    s = (
        _clip(front / c.max_laser_range, 0.0, 1.0),
        _clip(x.speed / c.max_speed, -1.0, 1.0),
        _clip((x.temperature - x.optimal_temperature) / c.temperature_scale, -1.0, 1.0),
        _clip(x.goal_distance / c.goal_distance_scale, 0.0, 1.0),
        _clip(wrap_angle(x.goal_angle) / math.pi, -1.0, 1.0),
        _clip(x.distance_to_edge / x.network_range, -1.0, 1.0) if x.network_range > 0 else -1.0,
        _clip(x.known_fraction_near, 0.0, 1.0),
        _clip(x.information_gain_m2 / c.gain_scale, 0.0, 1.0),
        _clip(x.cloud_staleness / c.staleness_scale, 0.0, 1.0) if not math.isnan(x.cloud_staleness) else 1.0,
    )
    return np.asarray(s, dtype=np.float32)


def state_dict(state: np.ndarray) -> dict[str, float]:
    """Names to values, for logs and the decision message."""
    return {n: float(v) for n, v in zip(STATE_NAMES, state)}


# --- reward ------------------------------------------------------------------------------------

@dataclass
class RewardConfig:
    """Weights of the offloading reward (module docstring); ``priority`` presets override them."""
    priority: str = param("balance", "Weight preset: awareness, balance or cloud_efficiency (the thesis' "
                          "NavigationEnvROS priority); custom keeps the values below",
                          choices=("awareness", "balance", "cloud_efficiency", "custom"))
    w_collision: float = param(10.0, "Penalty per collision", lo=0.0, hi=1.0e6)
    w_distance: float = param(1.0, "Reward per metre of progress toward the goal (penalty if receding)",
                              lo=0.0, hi=1.0e6)
    w_time: float = param(0.1, "Penalty per second of the episode", lo=0.0, hi=1.0e6)
    w_compute: float = param(0.05, "Penalty per step for computation, times scan_computation / (beams x "
                             "max range): a 12 m cloud step costs about 10x a 1.2 m robot step", lo=0.0, hi=1.0e6)
    w_cloud_query: float = param(0.2, "Penalty per cloud query (also when the link is down)", lo=0.0, hi=1.0e6)
    w_stale: float = param(0.2, "Penalty per step while the cloud map is stale", lo=0.0, hi=1.0e6)
    stale_after: float = param(10.0, "The cloud map is stale this many seconds after its stamp", lo=0.0, hi=1.0e6)
    stale_distance: float = param(8.0, "... or once the robot is this far from where the cloud last scanned, m "
                                  "(it went over the cloud-scanned area)", lo=0.0, hi=1.0e6)
    k1: float = param(0.05, "Offload benefit per m^2 of map gained from a cloud result (eq. 2.6)",
                      lo=0.0, hi=1.0e6)
    temperature_floor: float = param(1.0, "|T - T_opt| below this, deg C, counts as this (guards eq. 2.6's "
                                     "division at T = T_opt)", lo=1.0e-6, hi=1000.0)
    w_goal: float = param(10.0, "Reward for reaching the goal", lo=0.0, hi=1.0e6)

    def __post_init__(self):
        validate(self, "RewardConfig")

    def resolved(self) -> "RewardConfig":
        """This config with its priority preset applied (custom: unchanged)."""
        if self.priority == "custom":
            return self
        return replace(self, **PRIORITY_PRESETS[self.priority])


PRIORITY_PRESETS: dict[str, dict[str, float]] = {
    # situational awareness first: cheap queries, a strong benefit, staleness punished
    "awareness": dict(w_compute=0.02, w_cloud_query=0.05, w_stale=0.5, k1=0.1),
    # the defaults of RewardConfig
    "balance": dict(w_compute=0.05, w_cloud_query=0.2, w_stale=0.2, k1=0.05),
    # cloud use is expensive: offload only when it pays
    "cloud_efficiency": dict(w_compute=0.1, w_cloud_query=0.6, w_stale=0.05, k1=0.03),
}


@dataclass
class StepOutcome:
    """What happened during one decision step, as the reward needs it."""
    action: int
    dt: float                        # s
    collided: bool
    goal_distance_before: float      # m
    goal_distance_after: float       # m
    scan_computation: float          # range x beams processed this step (costs.scan_computation)
    beams: int
    cloud_result_gain_m2: float      # m^2 the fused map gained from cloud results merged this step
    capacity_ratio: float            # r_ij: capacity at the robot / capacity at the access point (0: down)
    temperature: float
    optimal_temperature: float
    cloud_staleness: float           # s (inf: no cloud result yet)
    distance_from_cloud_scan: float  # m from where the last merged cloud scan was taken (inf: none)
    reached_goal: bool


def compute_reward(o: StepOutcome, config: RewardConfig, max_laser_range: float = 12.0
                   ) -> tuple[float, dict[str, float]]:
    """Total reward and its named terms (they sum to the total)."""
    c = config.resolved()
    stale = (o.cloud_staleness > c.stale_after) or (o.distance_from_cloud_scan > c.stale_distance)
    temperature_impact = 1.0 / max(abs(o.temperature - o.optimal_temperature), c.temperature_floor)
    terms = {
        "collision": -c.w_collision * float(o.collided),
        "distance_gain": c.w_distance * (o.goal_distance_before - o.goal_distance_after),
        "time": -c.w_time * o.dt,
        "computation": -c.w_compute * o.scan_computation / max(1.0, o.beams * max_laser_range),
        "cloud_query": -c.w_cloud_query * float(o.action == CLOUD),
        "stale_cloud": -c.w_stale * float(stale),
        "offload_benefit": c.k1 * max(0.0, o.cloud_result_gain_m2) * temperature_impact
                           * _clip(o.capacity_ratio, 0.0, 1.0),
        "goal": c.w_goal * float(o.reached_goal),
    }
    return float(sum(terms.values())), terms
