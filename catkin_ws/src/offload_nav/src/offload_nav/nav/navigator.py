"""The navigator: costmap, global planner, DWA local planner and recoveries behind one ROS-free class.

:class:`Navigator` is what the ``navigator`` node (a move_base drop-in) and the gymnasium training env
both drive. Each control cycle, given the map (a :class:`~offload_nav.core.grid.Grid` in the ``map`` frame),
the robot's pose and velocity, the goal and the time, :meth:`Navigator.step` returns the velocity command
and a status::

    nav = Navigator()                       # or Navigator(NavigatorConfig(), CostmapConfig(...), ...)
    out = nav.step(grid, (x, y, yaw), (vx, wz), goal=(gx, gy), t=sim_time)   # goal: (x, y) or (x, y, yaw)
    sim.command(out.vx, out.wz)
    if out.status in (NavStatus.SUCCEEDED, NavStatus.FAILED, NavStatus.NO_PATH): ...   # out.reason says why

Internally it rebuilds the costmap when the grid changes (or the robot / goal nears its edge), replans
when the map changed under the remaining path, when the path is blocked, after a recovery and every
``1 / planner_frequency`` s (when > 0), and runs the recoveries of :mod:`offload_nav.nav.recovery` when stuck.
The planner does not run every cycle: a cycle without a new map costs one DWA evaluation.
"""
from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field
from typing import Optional, Sequence

import numpy as np

from offload_nav.core.geometry import wrap_angle
from offload_nav.core.grid import Grid
from offload_nav.core.params import param, validate
from offload_nav.nav.costmap import INSCRIBED, Costmap, CostmapConfig
from offload_nav.nav.dwa import DWAConfig, DWAPlanner, DWAResult
from offload_nav.nav.global_planner import GlobalPlanner, Plan, PlannerConfig
from offload_nav.nav.recovery import ProgressMonitor, RecoveryBehavior, RecoveryConfig


class NavStatus(str, enum.Enum):
    IDLE = "IDLE"              # no goal
    ACTIVE = "ACTIVE"          # driving, planning or recovering
    SUCCEEDED = "SUCCEEDED"    # within xy_goal_tolerance (and yaw_goal_tolerance), stopped
    FAILED = "FAILED"          # invalid goal, stuck, no progress (reason says which)
    NO_PATH = "NO_PATH"        # the planner found no path for planner_patience seconds

    @property
    def terminal(self) -> bool:
        return self in (NavStatus.SUCCEEDED, NavStatus.FAILED, NavStatus.NO_PATH)


@dataclass
class NavigatorConfig:
    """Navigator-level parameters (navigator ``~params``; see config/navigator.yaml)."""
    planner_frequency: float = param(0.0, "Periodic replanning rate, Hz; 0 replans only when needed (map "
                                          "changed under the path, path blocked, after a recovery) as "
                                          "move_base's default", lo=0.0, hi=100.0)
    replan_on_map_change: bool = param(True, "Replan when a new map changes the cost of the remaining path")
    switch_hysteresis: float = param(0.0, "A replan that is not forced (map change, periodic) switches "
                                          "routes only when the new one is this fraction cheaper than "
                                          "following the current path; 0 always takes the new plan (the "
                                          "kept route's potential is stale, which can trap the DWA)",
                                     lo=0.0, hi=0.99)
    lookahead_check: float = param(6.0, "Length of the remaining path, m, checked for blocking and changes "
                                        "on each new map (0: all of it)", lo=0.0, hi=1.0e4)

    max_goal_distance: float = param(200.0, "Goals farther than this, m, from the map (or the robot) are refused: "
                                            "the costmap must cover robot and goal", lo=1.0, hi=1.0e5)

    def __post_init__(self):
        validate(self, "NavigatorConfig")


@dataclass
class NavOutput:
    """What one :meth:`Navigator.step` returns."""
    vx: float
    wz: float
    status: NavStatus
    reason: str = ""
    mode: str = ""                                    # idle, plan, follow, stop, rotate_to_goal, recovery:<kind>, done
    plan: Optional[np.ndarray] = None                 # (K, 2) global plan, map frame
    dwa: Optional[DWAResult] = None                   # all scored trajectories of this cycle
    replanned: bool = False
    distance_to_goal: float = math.inf                # straight-line metres
    recoveries: int = 0

    @property
    def local_plan(self) -> Optional[np.ndarray]:
        """(T, 3) the chosen trajectory (rolled out on demand: the node publishes it, the env does not)."""
        return self.dwa.best_trajectory if self.dwa is not None else None


class GoalError(ValueError):
    """A goal that cannot be navigated to (not finite, inside an obstacle)."""


@dataclass
class _Goal:
    x: float
    y: float
    yaw: Optional[float]
    t: float
    key: tuple = field(default=())


class Navigator:
    """Global + local planning with recovery for one robot (see the module docstring)."""

    def __init__(self, config: NavigatorConfig | None = None, costmap: CostmapConfig | None = None,
                 planner: PlannerConfig | None = None, dwa: DWAConfig | None = None,
                 recovery: RecoveryConfig | None = None):
        self.config = config or NavigatorConfig()
        self.costmap_config = costmap or CostmapConfig()
        self.planner = GlobalPlanner(planner)
        self.dwa = DWAPlanner(dwa)
        self.recovery_config = recovery or RecoveryConfig()
        self.monitor = ProgressMonitor(self.recovery_config)
        self.costmap: Optional[Costmap] = None
        self._grid_ref: Optional[Grid] = None
        self._grid_copy: Optional[np.ndarray] = None
        self._grid_geom: tuple = ()
        self.goal: Optional[_Goal] = None
        self.status = NavStatus.IDLE
        self.reason = ""
        self.plan: Optional[Plan] = None
        self.last_t: Optional[float] = None
        self._rejected_key: tuple = ()
        self._reset_goal_state()

    # --- goals ---------------------------------------------------------------------------------
    def _reset_goal_state(self) -> None:
        self.plan = None
        self._path_index = 0
        self._plan_t = -math.inf
        self._plan_fail_since: Optional[float] = None
        self._no_traj_since: Optional[float] = None
        self._recovery: Optional[RecoveryBehavior] = None
        self._recoveries = 0
        self._recovery_turn = 0
        self._need_plan = True
        self._plan_optional = False
        self._xy_latched = False
        self._rotating = False
        self._path_costs = np.zeros(0, dtype=np.uint8)

    def set_goal(self, x: float, y: float, yaw: Optional[float] = None, t: float = 0.0,
                 grid: Optional[Grid] = None) -> None:
        """Starts a new goal (map frame). Raises GoalError for a non-finite goal or one inside an
        obstacle of ``grid`` (when given); the navigator is then FAILED with that reason."""
        self._reset_goal_state()
        self.goal = None
        values = (x, y) + (() if yaw is None else (yaw,))
        try:
            finite = all(math.isfinite(float(v)) for v in values)
        except (TypeError, ValueError):
            finite = False
        if not finite:
            self._finish(NavStatus.FAILED, f"invalid goal: {values} is not finite")
            raise GoalError(self.reason)
        self.goal = _Goal(float(x), float(y), None if yaw is None else wrap_angle(float(yaw)), t,
                          (float(x), float(y), None if yaw is None else float(yaw)))
        self.status, self.reason = NavStatus.ACTIVE, ""
        self.monitor.reset(None, t)
        if grid is not None:
            reason = self.check_goal(grid, x, y)
            if reason:
                self._finish(NavStatus.FAILED, f"invalid goal: {reason}")
                raise GoalError(self.reason)

    def check_goal(self, grid: Grid, x: float, y: float) -> str:
        """Why a goal is invalid on ``grid`` ('' when it is fine): inside an obstacle."""
        if not (math.isfinite(x) and math.isfinite(y)):
            return f"({x}, {y}) is not finite"
        if grid.size:
            x0, y0, x1, y1 = grid.extent()
            far = math.hypot(max(x0 - x, 0.0, x - x1), max(y0 - y, 0.0, y - y1))
            if far > self.config.max_goal_distance:
                return (f"({x:.1f}, {y:.1f}) is {far:.0f} m outside the map (max_goal_distance "
                        f"{self.config.max_goal_distance:.0f} m)")
        r, c = grid.world_to_cell(x, y)
        if grid.contains_cell(r, c) and int(grid.data[r, c]) >= self.costmap_config.lethal_threshold:
            return f"({x:.2f}, {y:.2f}) is inside an obstacle (map value {int(grid.data[r, c])})"
        return ""

    def cancel(self) -> None:
        """Drops the goal; the next step returns IDLE and a zero command."""
        self.goal = None
        self.status, self.reason = NavStatus.IDLE, "cancelled"
        self._reset_goal_state()

    def reset(self) -> None:
        """Forgets the goal, the map and the clock (a new episode: time may restart at 0)."""
        self.cancel()
        self.reason = ""
        self.costmap = None
        self._grid_ref, self._grid_copy, self._grid_geom = None, None, ()
        self.last_t = None
        self._rejected_key = ()
        self.monitor.reset(None, 0.0)

    def _finish(self, status: NavStatus, reason: str = "") -> None:
        self.status, self.reason = status, reason
        self._recovery = None

    # --- map -----------------------------------------------------------------------------------
    def _grid_changed(self, grid: Grid) -> bool:
        geom = (grid.resolution, grid.origin_x, grid.origin_y, grid.data.shape)
        # read-only data (the fusion's grids) that is the very array compared last cannot have changed
        if grid is self._grid_ref and grid.data is self._grid_copy and not grid.data.flags.writeable \
                and geom == self._grid_geom:
            return False
        if grid is self._grid_ref and geom == self._grid_geom and self._grid_copy is not None \
                and np.array_equal(grid.data, self._grid_copy):
            return False
        if geom == self._grid_geom and self._grid_copy is not None and np.array_equal(grid.data, self._grid_copy):
            self._grid_ref = grid
            if not grid.data.flags.writeable:
                self._grid_copy = grid.data
            return False
        self._grid_ref, self._grid_geom = grid, geom
        self._grid_copy = grid.data if not grid.data.flags.writeable else grid.data.copy()
        return True

    def update_map(self, grid: Grid, pose: tuple[float, float, float]) -> bool:
        """Rebuilds the costmap when needed; True when the map content changed."""
        changed = self._grid_changed(grid)
        include = [(pose[0], pose[1])]
        if self.goal is not None:
            include.append((self.goal.x, self.goal.y))
        edge = self.costmap_config.unknown_margin * 0.5
        outside = self.costmap is None or any(not self.costmap.contains(px, py, edge) for px, py in include)
        if changed or outside:
            self.costmap = Costmap(grid, self.costmap_config, include, previous=self.costmap)
        return changed

    # --- the control cycle -------------------------------------------------------------------------
    def step(self, grid: Grid, pose: Sequence[float], velocity: Sequence[float] = (0.0, 0.0),
             goal: Optional[Sequence[float]] = None, t: float = 0.0) -> NavOutput:
        """One control cycle: the command (vx m/s, wz rad/s) and the status.

        ``grid``: the map (map frame); ``pose``: (x, y, yaw) in the map frame; ``velocity``: measured
        (vx, wz); ``goal``: (x, y) or (x, y, yaw) in the map frame, a different goal from the current one
        starts it anew (None keeps the current goal); ``t``: time in seconds (sim time), non-decreasing.

        The phases, in order, each may end the cycle: take the goal, check the inputs, the goal's
        distance limit, the map update, arrival (brake, turn to the goal's yaw), a goal found inside an
        obstacle, a running recovery, replanning, and following the plan (with stuck detection)."""
        t = float(t)
        dt = self._cycle_dt(t)
        if goal is not None:
            self._take_goal(goal, t, grid)
        if self.goal is None:
            status = self.status if self.status == NavStatus.FAILED else NavStatus.IDLE
            return NavOutput(0.0, 0.0, status, self.reason, "idle")
        inputs = self._checked_inputs(pose, velocity)
        if isinstance(inputs, NavOutput):
            return inputs
        pose3, vel = inputs
        x, y, _ = pose3
        g = self.goal
        dist = math.hypot(g.x - x, g.y - y)
        if dist > self.config.max_goal_distance:
            self._finish(NavStatus.FAILED, f"invalid goal: ({g.x:.1f}, {g.y:.1f}) is {dist:.0f} m from the "
                         f"robot (max_goal_distance {self.config.max_goal_distance:.0f} m)")
            return self._out(0.0, 0.0, "done")
        changed = self.update_map(grid, pose3)
        if self.monitor.anchor is None:
            self.monitor.reset(pose3, t)
        out = self._at_goal(pose3, vel, dt, dist)
        if out is not None:
            return out
        # the goal may turn out to be inside an obstacle once the map shows it
        if changed and bool(self.costmap.lethal_at(g.x, g.y)):
            self._finish(NavStatus.FAILED, f"invalid goal: ({g.x:.2f}, {g.y:.2f}) is inside an obstacle")
            return self._out(0.0, 0.0, "done", dist=dist)
        self._mark_replans(changed, x, y, t)
        out = self._run_recovery(pose3, t, dt, dist)
        if out is not None:
            return out
        replanned = self._need_plan
        if replanned:
            out, replanned = self._replan(x, y, t, vel, dt, dist)
            if out is not None:
                return out
        return self._follow(pose3, vel, t, dt, dist, replanned)

    def _cycle_dt(self, t: float) -> float:
        """The cycle's period from the measured time step (clamped to 0.5-4 periods); a time jump back
        (an env reset) restarts the timers."""
        if self.last_t is not None and t < self.last_t:
            self.monitor.reset(None, t)
            self._plan_t = -math.inf
            self._plan_fail_since = self._no_traj_since = None
        dt_meas = None if self.last_t is None else t - self.last_t
        self.last_t = t
        dt = self.dwa.period
        if dt_meas is not None and 0.0 < dt_meas < 1.0:
            dt = min(max(dt_meas, 0.5 * self.dwa.period), 4.0 * self.dwa.period)
        return dt

    def _take_goal(self, goal: Sequence[float], t: float, grid: Grid) -> None:
        """A goal that differs from the current one (and from the last rejected one) starts anew."""
        key = tuple(float(v) for v in goal)
        key = key if len(key) == 3 else (key[0], key[1], None)
        same = self.goal is not None and key == self.goal.key
        rejected = self.goal is None and self.status == NavStatus.FAILED and key == self._rejected_key
        if not (same or rejected):
            try:
                self.set_goal(*goal[:3], t=t, grid=grid)
            except GoalError:
                self._rejected_key = key

    def _checked_inputs(self, pose, velocity):
        """((x, y, yaw), (vx, wz)) as floats, or the output that stops the robot on a bad pose / a
        finished goal (a non-finite velocity counts as standing still)."""
        try:
            x, y, yaw = (float(v) for v in pose)
            vx, wz = (float(v) for v in velocity)
        except (TypeError, ValueError):
            return self._out(0.0, 0.0, "stop", reason="invalid pose or velocity")
        if not all(math.isfinite(v) for v in (x, y, yaw)):
            return self._out(0.0, 0.0, "stop", reason="pose is not finite")
        if not (math.isfinite(vx) and math.isfinite(wz)):
            vx, wz = 0.0, 0.0
        if self.status.terminal:
            return self._out(0.0, 0.0, "done")
        return (x, y, yaw), (vx, wz)

    def _at_goal(self, pose3, vel, dt: float, dist: float) -> Optional[NavOutput]:
        """Within the goal tolerance: brake, then turn to the goal's yaw (None: not there yet)."""
        c, g = self.dwa.config, self.goal
        if not (dist <= c.xy_goal_tolerance or (c.latch_xy_goal_tolerance and self._xy_latched)):
            self._xy_latched = self._rotating = False
            return None
        self._xy_latched = True
        self._recovery = None
        if not self._rotating and not self.dwa.stopped(vel):
            bx, bw = self.dwa.brake(vel, dt)
            return self._out(bx, bw, "stop", dist=dist)
        if g.yaw is None:
            self._finish(NavStatus.SUCCEEDED, "goal reached")
            return self._out(0.0, 0.0, "done", dist=dist)
        self._rotating = True        # dwa_local_planner latches this: no braking between turns
        x, y, yaw = pose3
        _, w_cmd, state = self.dwa.rotate_to(yaw, g.yaw, vel, dt, self.costmap, x, y)
        if state == "done":
            self._finish(NavStatus.SUCCEEDED, "goal reached")
            return self._out(0.0, 0.0, "done", dist=dist)
        if state == "blocked":
            self._finish(NavStatus.FAILED, "at the goal position, but obstacles block the turn to its yaw")
            return self._out(0.0, 0.0, "done", dist=dist)
        return self._out(0.0, w_cmd, "rotate_to_goal", dist=dist)

    def _mark_replans(self, changed: bool, x: float, y: float, t: float) -> None:
        """A new map that blocks or changes the path, or the periodic planner_frequency, asks for a plan."""
        if self.plan is not None and self.plan.ok:
            self._advance_path_index(x, y)
            if changed:
                why = self._path_affected()
                if why == "blocked":
                    self._need_plan, self._plan_optional = True, False
                elif why and not self._need_plan:
                    self._need_plan, self._plan_optional = True, True
        f = self.config.planner_frequency
        if f > 0.0 and t - self._plan_t >= 1.0 / f and not self._need_plan:
            self._need_plan, self._plan_optional = True, True

    def _run_recovery(self, pose3, t: float, dt: float, dist: float) -> Optional[NavOutput]:
        """A running recovery has the wheel; when it ends, a new plan is due (None: no recovery running)."""
        if self._recovery is None:
            return None
        cmd = self._recovery.command(pose3, t, self.costmap, dt)
        if cmd is not None:
            return self._out(cmd[0], cmd[1], f"recovery:{self._recovery.kind}", dist=dist)
        self._recovery = None
        self._need_plan = True
        self.monitor.anchor, self.monitor.anchor_t = pose3, t
        self._no_traj_since = None
        return None

    def _replan(self, x: float, y: float, t: float, vel, dt: float, dist: float):
        """(output that ends the cycle or None, whether the plan changed). A plan that is optional and
        not better by switch_hysteresis keeps the current route; no plan for planner_patience: NO_PATH."""
        cm, g = self.costmap, self.goal
        plan = self.planner.plan(cm, (x, y), (g.x, g.y))
        self._plan_t = t
        if plan.ok and self._plan_optional and self.config.switch_hysteresis > 0.0 and \
                self.plan is not None and self.plan.ok and not self._better(plan, x, y):
            # keep the current route (its costs now those of this map): no flip-flopping between
            # two nearly equal routes as the map fills in
            self._path_costs = cm.cost_at(self.plan.path[:, 0], self.plan.path[:, 1])
            self._need_plan = self._plan_optional = False
            return None, False
        if plan.ok:
            self.plan = plan
            self._path_index = 0
            self._path_costs = cm.cost_at(plan.path[:, 0], plan.path[:, 1])
            self._need_plan = self._plan_optional = False
            self._plan_fail_since = None
            self.monitor.rebase(float(plan.distance_to_goal(x, y)))
            return None, True
        self.plan = None
        if self._plan_fail_since is None:
            self._plan_fail_since = t
        if t - self._plan_fail_since >= self.recovery_config.planner_patience:
            self._finish(NavStatus.NO_PATH, plan.reason)
            return self._out(0.0, 0.0, "done", dist=dist, replanned=True), True
        bx, bw = self.dwa.brake(vel, dt)
        return self._out(bx, bw, "plan", reason=plan.reason, dist=dist, replanned=True), True

    def _follow(self, pose3, vel, t: float, dt: float, dist: float, replanned: bool) -> NavOutput:
        """DWA along the plan; no progress for progress_timeout fails; no valid trajectory for
        controller_patience or oscillation starts the next recovery (after max_recoveries: FAILED)."""
        x, y, yaw = pose3
        c, rc = self.dwa.config, self.recovery_config
        near_goal = dist <= c.forward_point_distance + c.xy_goal_tolerance
        res = self.dwa.compute(pose3, vel, self.costmap, self.plan, dt, near_goal=near_goal)
        self.monitor.moved(pose3, t)
        if self.monitor.update_progress(float(self.plan.distance_to_goal(x, y)), t):
            self._recoveries = 0
        if self.monitor.no_progress_for(t) > rc.progress_timeout:
            self._finish(NavStatus.FAILED, f"no progress toward the goal for {rc.progress_timeout:g} s")
            return self._out(0.0, 0.0, "done", dist=dist, dwa=res, replanned=replanned)
        stuck = ""
        if res.valid:
            self._no_traj_since = None
        else:
            if self._no_traj_since is None:
                self._no_traj_since = t
            if t - self._no_traj_since >= rc.controller_patience:
                stuck = "no valid trajectory"
        if not stuck and self.monitor.oscillating(t):
            stuck = f"moved less than {rc.oscillation_distance:g} m in {rc.oscillation_timeout:g} s"
        if stuck:
            if self._recoveries >= rc.max_recoveries or not rc.recovery_behaviors:
                self._finish(NavStatus.FAILED, f"stuck ({stuck}) after {self._recoveries} recoveries")
                return self._out(0.0, 0.0, "done", dist=dist, dwa=res, replanned=replanned)
            kind = rc.recovery_behaviors[self._recovery_turn % len(rc.recovery_behaviors)]
            self._recovery_turn += 1
            self._recoveries += 1
            self._recovery = RecoveryBehavior(kind, rc, pose3, t, self._turn_direction(x, y, yaw))
            self._no_traj_since = None
            self.monitor.anchor, self.monitor.anchor_t = pose3, t
            cmd = self._recovery.command(pose3, t, self.costmap, dt) or (0.0, 0.0)
            return self._out(cmd[0], cmd[1], f"recovery:{kind}", reason=stuck, dist=dist, dwa=res,
                             replanned=replanned)
        if not res.valid:
            bx, bw = self.dwa.brake(vel, dt)
            return self._out(bx, bw, "stop", reason="no valid trajectory", dist=dist, dwa=res, replanned=replanned)
        return self._out(res.vx, res.wz, "follow", dist=dist, dwa=res, replanned=replanned)

    # --- helpers -------------------------------------------------------------------------------
    def _turn_direction(self, x: float, y: float, yaw: float) -> float:
        """Rotate toward the plan's direction (or the goal)."""
        tx, ty = (self.goal.x, self.goal.y)
        if self.plan is not None and self.plan.ok and len(self.plan.path) > 1:
            i = min(self._path_index + 10, len(self.plan.path) - 1)
            tx, ty = self.plan.path[i]
        return 1.0 if wrap_angle(math.atan2(ty - y, tx - x) - yaw) >= 0 else -1.0

    def _advance_path_index(self, x: float, y: float) -> None:
        path = self.plan.path
        lo = self._path_index
        hi = min(len(path), lo + 200)
        d = np.hypot(path[lo:hi, 0] - x, path[lo:hi, 1] - y)
        if d.size:
            self._path_index = lo + int(np.argmin(d))

    def _better(self, plan: Plan, x: float, y: float) -> bool:
        """Whether ``plan`` beats following the current path on the current costmap by more than
        ``switch_hysteresis`` (or the current path is no longer traversable)."""
        path = np.vstack([[x, y], self.plan.path[self._path_index + 1:]])
        if len(path) < 2:
            return True
        cost = self.costmap.cost_at(path[1:, 0], path[1:, 1]).astype(np.float64)
        if (cost >= INSCRIBED).any():
            return True
        step = 1.0 + self.planner.config.cost_factor * cost / 252.0
        old = float((np.hypot(*np.diff(path, axis=0).T) * step).sum())
        return plan.cost < (1.0 - self.config.switch_hysteresis) * old

    def _path_affected(self) -> str:
        """'blocked' when the remaining path (lookahead_check metres of it) is blocked, 'changed' when
        (replan_on_map_change) the new map changed the cost of one of its cells, else ''."""
        path = self.plan.path
        i0 = self._path_index
        i1 = len(path)
        L = self.config.lookahead_check
        if L > 0.0 and i1 - i0 > 1:
            seg = np.hypot(*np.diff(path[i0:], axis=0).T)
            i1 = min(i1, i0 + int(np.searchsorted(np.cumsum(seg), L)) + 2)
        i0 = min(i0 + 1, i1)
        if i1 <= i0:
            return ""
        cost = self.costmap.cost_at(path[i0:i1, 0], path[i0:i1, 1])
        if (cost >= INSCRIBED).any():
            return "blocked"
        if self.config.replan_on_map_change and not np.array_equal(cost, self._path_costs[i0:i1]):
            return "changed"
        return ""

    def _out(self, vx: float, wz: float, mode: str, reason: str = "", dist: float = math.inf,
             dwa: Optional[DWAResult] = None, replanned: bool = False) -> NavOutput:
        plan = self.plan.path[self._path_index:] if self.plan is not None and self.plan.ok else None
        return NavOutput(float(vx), float(wz), self.status, reason or self.reason, mode, plan, dwa,
                         replanned, dist, self._recoveries)
