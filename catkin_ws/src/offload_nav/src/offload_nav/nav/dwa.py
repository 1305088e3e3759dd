"""DWA local planner in the manner of ROS's dwa_local_planner, its scoring in C++ (``_nav_core``).

Each control cycle samples ``vx_samples x vth_samples`` velocities (plus ``vth = 0``) in the *dynamic
window*: the velocities reachable from the current ones within one controller period at the
acceleration limits, clipped to the velocity limits. Every sample is forward-simulated at constant
velocity over ``sim_time`` (exact arcs, steps of ``sim_granularity`` m / ``angular_sim_granularity``
rad) and scored in one pass of the C++ core (the same arithmetic as :func:`rollout`,
:meth:`Costmap.footprint_collides` and the plan's distances, which the tests compare it with), with
dwa_local_planner's critics (the plan terms need no rollout, and bound a sample's cost from below: the
core rolls samples out in the order of that bound and stops once it exceeds the best cost found, unless
``score_all`` asks for every sample's cost, for display):

``cost = path_distance_bias * 0.5 * (path_dist(end) + path_dist(front))``
``     + goal_distance_bias * 0.5 * (goal_dist(end) + goal_dist(front))``
``     + occdist_scale * max costmap cost along the trajectory``
``     + twirling_scale * |vth| + speed_bias * (1 - vx / max_vel_x)``

with distances in metres: ``path_dist`` to the global plan, ``goal_dist`` the plan's potential (the
cost-weighted distance to the goal along free space), ``front`` the point ``forward_point_distance``
ahead of the trajectory's end (the alignment critics; dropped near the goal as dwa_local_planner does).
A trajectory whose padded footprint touches an obstacle within ``sim_time + stop_time_buffer``, whose end
is unreachable, or which is too slow to count (below ``min_vel_trans`` and ``min_vel_theta``) is invalid.
dwa_local_planner has no explicit speed critic (its goal critic rewards speed); ``speed_bias`` adds the
classic DWA velocity term and is small by default.

Near the goal dwa_local_planner's latched stop-and-rotate behaviour applies: within
``xy_goal_tolerance`` the robot brakes at the acceleration limits, then turns to the goal's yaw (when it
has one) and the goal is reached once stopped and within ``yaw_goal_tolerance``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from offload_nav.core.geometry import wrap_angle
from offload_nav.core.params import ConfigError, param, validate
from offload_nav.nav.costmap import Costmap
from offload_nav.nav.global_planner import Plan

try:
    from offload_nav._nav_core import dwa_critics, dwa_samples, dwa_score
    _CORE_ERROR: Optional[ImportError] = None
except ImportError as _exc:  # pragma: no cover - depends on the build
    dwa_score = dwa_critics = dwa_samples = None
    _CORE_ERROR = _exc

_NO_STACK = np.zeros((1, 1, 1), dtype=bool)


@dataclass
class DWAConfig:
    """Local planner parameters, dwa_local_planner's names, Jackal values (see config/dwa.yaml)."""
    max_vel_x: float = param(0.5, "Maximum forward velocity, m/s (Jackal: 0.5 in jackal_navigation, up to "
                                  "2.0)", lo=0.0, lo_open=True, hi=10.0)
    min_vel_x: float = param(0.0, "Minimum x velocity, m/s (negative allows driving backwards)", lo=-10.0, hi=10.0)
    max_vel_trans: float = param(0.5, "Maximum translational speed |v|, m/s (caps max_vel_x)", lo=0.0,
                                 lo_open=True, hi=10.0)
    min_vel_trans: float = param(0.1, "Slower trajectories must turn at least min_vel_theta to be valid, m/s",
                                 lo=0.0, hi=10.0)
    max_vel_theta: float = param(1.57, "Maximum rotational speed |vth|, rad/s", lo=0.0, lo_open=True, hi=20.0)
    min_vel_theta: float = param(0.3, "Minimum |vth| of an in-place rotation, rad/s", lo=0.0, hi=20.0)
    acc_lim_x: float = param(2.5, "Linear acceleration limit, m/s^2 (dynamic window)", lo=0.0, lo_open=True,
                             hi=100.0)
    acc_lim_theta: float = param(3.2, "Angular acceleration limit, rad/s^2 (dynamic window)", lo=0.0,
                                 lo_open=True, hi=200.0)
    controller_frequency: float = param(20.0, "Control cycles per second, Hz (move_base's name): one cycle is "
                                              "the dynamic window's period and the node's cmd_vel rate",
                                        lo=1.0, hi=200.0)
    sim_time: float = param(1.7, "Forward simulation horizon, s (Jackal: 1.7 - 2.0)", lo=0.1, hi=10.0)
    sim_granularity: float = param(0.025, "Step between simulated poses, m", lo=0.001, hi=1.0)
    angular_sim_granularity: float = param(0.1, "Step between simulated poses, rad", lo=0.001, hi=1.0)
    vx_samples: int = param(20, "Linear velocity samples", lo=1, hi=200)
    vth_samples: int = param(20, "Rotational velocity samples (a vth = 0 sample is added)", lo=1, hi=400)
    path_distance_bias: float = param(32.0, "Weight of staying close to the global plan (per m)", lo=0.0,
                                      hi=1.0e4)
    goal_distance_bias: float = param(24.0, "Weight of getting closer to the goal along the plan (per m)",
                                      lo=0.0, hi=1.0e4)
    occdist_scale: float = param(0.01, "Weight of the highest costmap cost (0..252) along a trajectory",
                                 lo=0.0, hi=1.0e3)
    twirling_scale: float = param(0.0, "Weight of |vth|, rad/s (penalises spinning)", lo=0.0, hi=1.0e3)
    speed_bias: float = param(1.0, "Weight of (1 - vx / max_vel_x): the classic DWA velocity term (not in "
                                   "dwa_local_planner)", lo=0.0, hi=1.0e3)
    forward_point_distance: float = param(0.325, "Distance ahead of a trajectory's end of the point scored "
                                                 "for alignment, m", lo=0.0, hi=10.0)
    stop_time_buffer: float = param(0.2, "A trajectory must stay collision-free this long beyond sim_time, s",
                                    lo=0.0, hi=10.0)
    xy_goal_tolerance: float = param(0.2, "Goal reached within this distance, m (Jackal: 0.2)", lo=0.0,
                                     lo_open=True, hi=10.0)
    yaw_goal_tolerance: float = param(0.1, "Goal yaw reached within this angle, rad (when the goal has a yaw)",
                                      lo=0.0, lo_open=True, hi=math.pi)
    latch_xy_goal_tolerance: bool = param(False, "Once within xy_goal_tolerance, only rotate (even if the "
                                                 "robot drifts out while braking)")
    trans_stopped_vel: float = param(0.1, "Below this |vx|, m/s, the robot counts as stopped", lo=0.0, hi=10.0)
    theta_stopped_vel: float = param(0.1, "Below this |vth|, rad/s, the robot counts as stopped", lo=0.0, hi=20.0)

    def __post_init__(self):
        validate(self, "DWAConfig")
        if self.min_vel_x > self.max_vel_x:
            raise ConfigError(f"DWAConfig: min_vel_x {self.min_vel_x} > max_vel_x {self.max_vel_x}")


@dataclass
class DWAResult:
    """One cycle's choice and everything scored (arrays over the N samples)."""
    vx: float
    wz: float
    valid: bool                       # a collision-free trajectory was found (else the command is 0, 0)
    best: int                         # index of the chosen sample (-1 when none)
    samples: np.ndarray               # (N, 2) vx, vth
    costs: np.ndarray                 # (N,) total cost, inf for invalid samples
    valid_mask: np.ndarray            # (N,)
    collides: np.ndarray              # (N,) the footprint hits an obstacle
    rollout_of: tuple                 # (x, y, yaw, times): where the trajectories start, their times
    terms: dict = field(default_factory=dict)   # per-critic (N,) arrays
    rolled_out: Optional[np.ndarray] = None     # (N,) the sample was rolled out and costed; the others
    #                                             could not beat the best (their costs are inf, valid false)

    @property
    def trajectories(self) -> np.ndarray:
        """(N, T, 3) x, y, yaw over sim_time (computed on demand: only markers and tests look)."""
        x, y, yaw, times = self.rollout_of
        return np.stack(rollout(x, y, yaw, self.samples[:, 0], self.samples[:, 1], times), axis=-1)

    @property
    def best_trajectory(self) -> Optional[np.ndarray]:
        if self.best < 0:
            return None
        x, y, yaw, times = self.rollout_of
        s = self.samples[self.best:self.best + 1]
        return np.stack(rollout(x, y, yaw, s[:, 0], s[:, 1], times), axis=-1)[0]


def rollout(x: float, y: float, yaw: float, v: np.ndarray, w: np.ndarray, times: np.ndarray):
    """Poses (N, T) of constant-velocity arcs from (x, y, yaw) at ``times`` (T,), vectorised."""
    v = np.asarray(v, dtype=np.float64)[:, None]
    w = np.asarray(w, dtype=np.float64)[:, None]
    t = np.asarray(times, dtype=np.float64)[None, :]
    th = yaw + w * t
    straight = np.abs(w) < 1e-6
    ws = np.where(straight, 1.0, w)
    r = v / ws
    s0, c0 = math.sin(yaw), math.cos(yaw)
    sth, cth = np.sin(th), np.cos(th)
    xs = np.where(straight, x + v * t * c0, x + r * (sth - s0))
    ys = np.where(straight, y + v * t * s0, y - r * (cth - c0))
    return xs, ys, th


def _largest_magnitude(lo: float, hi: float, n: int) -> float:
    """The largest |value| of dwa_samples' n values on [lo, hi] (w = 0, when added, is never larger):
    the ends', which a linspace holds exactly, or the one sample's (the window's middle)."""
    return max(abs(lo), abs(hi)) if n > 1 else abs(0.5 * (lo + hi))


class DWAPlanner:
    """Samples, simulates and scores velocities; see the module docstring."""

    def __init__(self, config: DWAConfig | None = None, score_all: bool = False):
        """score_all: roll out and cost every sample (for display: the navigator node's ~trajectories).
        Without it only the samples that can still beat the best are rolled out (each sample's cost
        with occ = 0 bounds its cost), which chooses the same sample and cost."""
        if dwa_score is None:
            raise ImportError("offload_nav._nav_core is not built: run `make setup` "
                              f"(import failed: {_CORE_ERROR})") from _CORE_ERROR
        self.config = config or DWAConfig()
        self.score_all = score_all
        self._times_cache: dict = {}

    @property
    def period(self) -> float:
        return 1.0 / self.config.controller_frequency

    def samples(self, vx: float, wz: float, dt: Optional[float] = None) -> np.ndarray:
        """(N, 2) velocity samples of the dynamic window around the current (vx, wz)."""
        c = self.config
        # evenly spaced (np.linspace's values), w = 0 added when the window holds it, v major
        return dwa_samples(*self._window(vx, wz, dt), c.vx_samples, c.vth_samples)

    def _window(self, vx: float, wz: float, dt: Optional[float]) -> tuple[float, float, float, float]:
        """(lo_v, hi_v, lo_w, hi_w): the dynamic window around the current (vx, wz)."""
        c = self.config
        dt = self.period if dt is None else dt
        top = min(c.max_vel_x, c.max_vel_trans)
        bottom = max(c.min_vel_x, -c.max_vel_trans)
        lo_v = max(bottom, min(vx, top) - c.acc_lim_x * dt)
        hi_v = min(top, max(vx, bottom) + c.acc_lim_x * dt)
        lo_w = max(-c.max_vel_theta, min(wz, c.max_vel_theta) - c.acc_lim_theta * dt)
        hi_w = min(c.max_vel_theta, max(wz, -c.max_vel_theta) + c.acc_lim_theta * dt)
        if lo_v > hi_v:
            lo_v = hi_v = min(max(0.0, bottom), top)
        if lo_w > hi_w:
            lo_w = hi_w = 0.0
        return lo_v, hi_v, lo_w, hi_w

    def compute(self, pose: tuple[float, float, float], velocity: tuple[float, float], costmap: Costmap,
                plan: Plan, dt: Optional[float] = None, near_goal: bool = False) -> DWAResult:
        """Scores the dynamic window's samples; returns the best command (0, 0 when none is valid)."""
        c = self.config
        x, y, yaw = (float(v) for v in pose)
        lo_v, hi_v, lo_w, hi_w = window = self._window(float(velocity[0]), float(velocity[1]), dt)
        samp = dwa_samples(*window, c.vx_samples, c.vth_samples)
        v, w = samp[:, 0], samp[:, 1]
        if all(math.isfinite(e) for e in window):
            vmax = max(_largest_magnitude(lo_v, hi_v, c.vx_samples), 1e-9)
            wmax = max(_largest_magnitude(lo_w, hi_w, c.vth_samples), 1e-9)
        else:
            vmax = max(float(np.abs(v).max()), 1e-9)
            wmax = max(float(np.abs(w).max()), 1e-9)
        steps = int(math.ceil(max(c.sim_time * vmax / c.sim_granularity,
                                  c.sim_time * wmax / c.angular_sim_granularity, 1.0)))
        dt_sim = c.sim_time / steps
        extra = int(math.ceil(c.stop_time_buffer / dt_sim - 1e-9)) if c.stop_time_buffer > 0 else 0
        times = self._times(dt_sim, steps + extra)
        *scored, rolled_out = self._score(costmap, plan, x, y, yaw, v, w, vmax, times, steps, near_goal)
        collides = scored[0]
        costs, valid, best, path_cost, goal_cost, occ_cost, extra_cost = dwa_critics(
            v, w, *scored, c.path_distance_bias, c.goal_distance_bias, c.occdist_scale, c.twirling_scale,
            c.speed_bias, c.max_vel_x, c.max_vel_trans, c.min_vel_trans, c.min_vel_theta)
        terms = {"path": path_cost, "goal": goal_cost, "occ": occ_cost, "extra": extra_cost}
        rollout_of = (x, y, yaw, times[:steps])
        if best < 0:
            return DWAResult(0.0, 0.0, False, -1, samp, costs, valid, collides, rollout_of, terms, rolled_out)
        return DWAResult(float(v[best]), float(w[best]), True, best, samp, costs, valid, collides, rollout_of,
                         terms, rolled_out)

    def _times(self, dt_sim: float, n: int) -> np.ndarray:
        """The rollouts' times dt_sim * (1 .. n), read-only: a window's sizes repeat cycle after cycle."""
        key = (dt_sim, n)
        times = self._times_cache.get(key)
        if times is None:
            if len(self._times_cache) >= 64:
                self._times_cache.clear()
            times = self._times_cache[key] = dt_sim * np.arange(1, n + 1)
            times.flags.writeable = False
        return times

    def _score(self, costmap: Costmap, plan: Plan, x: float, y: float, yaw: float, v: np.ndarray,
               w: np.ndarray, vmax: float, times: np.ndarray, steps: int, near_goal: bool):
        """(collides, occ, path_end, goal_end, path_front, goal_front, rolled_out) of every sample, by the
        C++ core (unless score_all, bounded: see __init__):
        collision of the padded footprint over all ``times``; if the robot already touches an obstacle,
        by the centre only (so it can leave); if every motion grazes the padding, by the escape padding."""
        c = self.config
        reach = vmax * float(times[-1]) + 2.0 * costmap.resolution   # no pose lies farther
        box = (x - reach, y - reach, x + reach, y + reach)
        score_front = not (near_goal or c.forward_point_distance == 0.0)
        have_plan = plan.potential is not None and plan.path_distance is not None
        critics = None if self.score_all else (
            c.path_distance_bias, c.goal_distance_bias, c.occdist_scale, c.twirling_scale, c.speed_bias,
            c.max_vel_x, c.max_vel_trans, c.min_vel_trans, c.min_vel_theta)

        def run(mode: int, padding: Optional[float]):
            r0, c0, stack = costmap.collision_window(box, padding) if mode == 0 else (0, 0, _NO_STACK)
            return dwa_score(x, y, yaw, v, w, times, steps, c.forward_point_distance, score_front,
                             costmap.cost, costmap.origin_x, costmap.origin_y, costmap.resolution,
                             costmap.config.unknown_cost, mode, stack, r0, c0,
                             plan.potential if have_plan else None, plan.path_distance if have_plan else None,
                             plan.path_distance_far if have_plan else 0.0, plan.origin_x, plan.origin_y,
                             plan.resolution if have_plan else 1.0, critics)

        if costmap.pose_collides(x, y, yaw):
            scored = run(1, None)
        else:
            scored = run(0, None)
            if np.count_nonzero(scored[0]) == len(scored[0]):     # every sample collides (.all(), cheaper)
                scored = run(0, costmap.config.escape_padding)
        return scored

    # --- goal approach (dwa_local_planner's LatchedStopRotateController) -------------------------
    def stopped(self, velocity: tuple[float, float]) -> bool:
        c = self.config
        return abs(velocity[0]) <= c.trans_stopped_vel and abs(velocity[1]) <= c.theta_stopped_vel

    def brake(self, velocity: tuple[float, float], dt: Optional[float] = None) -> tuple[float, float]:
        """The command that slows the robot at the acceleration limits."""
        c = self.config
        dt = self.period if dt is None else dt
        vx, wz = velocity
        vx = math.copysign(max(0.0, abs(vx) - c.acc_lim_x * dt), vx)
        wz = math.copysign(max(0.0, abs(wz) - c.acc_lim_theta * dt), wz)
        return vx, wz

    def rotate_to(self, yaw: float, goal_yaw: float, velocity: tuple[float, float], dt: Optional[float] = None,
                  costmap: Optional[Costmap] = None, x: float = 0.0, y: float = 0.0) -> tuple[float, float, str]:
        """In-place rotation toward ``goal_yaw``: (0, wz, state), state 'done', 'turning' or 'blocked'
        (the footprint would hit an obstacle). The speed lets the robot stop at the goal yaw."""
        c = self.config
        dt = self.period if dt is None else dt
        err = wrap_angle(goal_yaw - yaw)
        if abs(err) <= c.yaw_goal_tolerance:
            return 0.0, 0.0, "done"
        speed = min(c.max_vel_theta, max(c.min_vel_theta, math.sqrt(2.0 * c.acc_lim_theta * abs(err) * 0.5)))
        wz = math.copysign(speed, err)
        cur = velocity[1]
        wz = min(max(wz, cur - c.acc_lim_theta * dt), cur + c.acc_lim_theta * dt)
        if costmap is not None and bool(costmap.footprint_collides(x, y, yaw + wz * dt * 3)) and \
                not bool(costmap.footprint_collides(x, y, yaw)):
            return 0.0, 0.0, "blocked"
        return 0.0, wz, "turning"
