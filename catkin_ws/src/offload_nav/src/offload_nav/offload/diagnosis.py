"""Why an episode failed or was slow, and a picture of it: ROS-free criteria on per-step records.

:class:`EpisodeRecorder` keeps one record per decision step (the env calls it; it only reads the
graph's state): time, true and SLAM pose, the navigator's status and remaining plan, and the *rise*:
how much the step's motion raised the goal's plan distance on the fused map held at the step's start
(the planner's potential, cost-weighted metres). It also keeps the map and plans of the step of the
longest detour (the navigator's remaining plan length minus the straight-line distance to the goal is
largest) for the picture, and at the episode's end the hindsight plan: start to goal on the last map.

:func:`diagnose` gives each episode one reason, the first that holds, in this order:

``collision``          the robot collided (a success with a collision too);
``lost_localisation``  the SLAM pose was once more than ``localisation_error`` off the true pose, or
                       the navigator reported the goal reached where it was not;
``known_dead_end``     the robot drove away from the goal on the map it held: over consecutive steps,
                       each raising the goal's plan distance on the map held at the step's start by more
                       than ``step_rise``, the distance rose by ``dead_end_rise`` in all (following a
                       plan made on an older map down a route the newer map shows closed does this;
                       following a current plan lowers the distance every step);
``stuck``              the navigator gave up stuck or without progress, or the robot stayed within
                       ``still_distance`` of one spot for ``still_time``;
``no_path``            the planner found no path (NO_PATH);
``timeout``            the episode ran out of time;
``failed``             the navigator failed for another reason (its reason is the detail);
``slow``               a success whose time to goal is over ``slow_factor`` times the reference time:
                       the hindsight plan's length at the DWA's ``max_vel_x``;
``ok``                 a success that is none of these.

A successful episode gets ``collision``, ``known_dead_end`` or ``stuck`` (still spell) only when it
was slow, except a collision, which always counts. Without records (the ROS env) only the summary's
collisions, time-out and the navigator's reason are judged (a NO_PATH end then reads ``failed``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Optional, Sequence

import numpy as np

from offload_nav.core.geometry import compose
from offload_nav.core.params import param, validate

REASONS = ("ok", "slow", "collision", "lost_localisation", "known_dead_end", "stuck", "no_path", "timeout",
           "failed")


@dataclass
class DiagnosisConfig:
    """Thresholds of the episode reasons (evaluate's ``--diagnosis``; see config/diagnosis.yaml)."""
    still_time: float = param(15.0, "stuck: seconds the robot stayed within still_distance of one spot",
                              lo=0.0, lo_open=True, hi=1.0e6)
    still_distance: float = param(0.25, "stuck: metres the robot must leave a spot by within still_time",
                                  lo=0.0, lo_open=True, hi=100.0)
    localisation_error: float = param(1.0, "lost_localisation: metres between the SLAM pose and the true "
                                           "pose at any step", lo=0.0, lo_open=True, hi=1000.0)
    dead_end_rise: float = param(2.0, "known_dead_end: total rise of the goal's plan distance, cost-weighted m, "
                                      "over consecutive steps that each drove away from the goal on the map "
                                      "held at the step's start", lo=0.0, lo_open=True, hi=1000.0)
    step_rise: float = param(0.05, "known_dead_end: a step counts when it raised that distance by more than "
                                   "this, m (less is the local planner's wiggle)", lo=0.0, hi=100.0)
    slow_factor: float = param(1.5, "slow: a success taking over this times the reference time (the hindsight "
                                    "plan's length, start to goal on the last fused map, at the DWA's max_vel_x)",
                               lo=1.0, hi=100.0)

    def __post_init__(self):
        validate(self, "DiagnosisConfig")


@dataclass
class Snapshot:
    """The moment of the longest detour: the fused map and the plans then (map frame)."""
    step: int                          # index into the records
    grid: object                       # the fused Grid
    plan: Optional[np.ndarray]         # (K, 2) the navigator's remaining global plan
    best: Optional[np.ndarray]         # (K, 2) the plan on this map from the robot's pose
    detour: float                      # m: remaining plan length minus straight-line distance


def path_length(path: Optional[np.ndarray], x: float, y: float) -> float:
    """Metres from (x, y) along ``path`` to its end (NaN without a path)."""
    if path is None or len(path) == 0:
        return math.nan
    p = np.asarray(path, dtype=np.float64)
    inner = float(np.hypot(*np.diff(p, axis=0).T).sum()) if len(p) > 1 else 0.0
    return math.hypot(p[0, 0] - x, p[0, 1] - y) + inner


class EpisodeRecorder:
    """Per episode: :meth:`start`, :meth:`record` after each decision step, :meth:`finish` at its end.
    Plans on the navigator's costmap with its own planner (the same configuration), so the
    navigator is not touched."""

    def __init__(self):
        self.start((0.0, 0.0, 0.0), (0.0, 0.0), math.nan)

    def start(self, start_world: Sequence[float], goal_map: Sequence[float], reference_speed: float,
              planner_config=None) -> None:
        """A new episode: the start pose (world frame; the map frame's origin), the goal (map frame),
        the speed the reference time assumes (m/s) and the navigator's planner configuration."""
        from offload_nav.nav.global_planner import GlobalPlanner
        self.planner = GlobalPlanner(planner_config)
        self.start_world = tuple(float(v) for v in start_world)
        self.goal_map = (float(goal_map[0]), float(goal_map[1]))
        self.reference_speed = float(reference_speed)
        self.records: list[dict] = []
        self.snapshot: Optional[Snapshot] = None
        self.reference_length = math.nan
        self._field = None              # the plan (its potential) on the map held at the last record
        self._last_xy: Optional[tuple] = None

    @property
    def reference_time(self) -> float:
        """Seconds the hindsight plan takes at the reference speed (NaN: no hindsight plan)."""
        if not (self.reference_speed > 0.0) or not math.isfinite(self.reference_length):
            return math.nan
        return self.reference_length / self.reference_speed

    def record(self, t: float, true_pose: Sequence[float], map_pose: Sequence[float], status: str,
               nav_reason: str, collisions: int, driven: float, grid, costmap,
               nav_plan: Optional[np.ndarray]) -> dict:
        """One step's record (also returned): ``map_pose`` the robot's SLAM pose (map frame),
        ``collisions`` and ``driven`` (m) since the episode's start, ``grid`` the fused map,
        ``costmap`` the navigator's, ``nav_plan`` its remaining global plan (map frame)."""
        mx, my = float(map_pose[0]), float(map_pose[1])
        est = compose(self.start_world, map_pose)
        loc_error = math.hypot(est[0] - true_pose[0], est[1] - true_pose[1])
        rise = math.nan
        if self._field is not None and self._last_xy is not None:
            d0 = float(self._field.distance_to_goal(*self._last_xy))
            d1 = float(self._field.distance_to_goal(mx, my))
            if math.isfinite(d0) and math.isfinite(d1):
                rise = d1 - d0
        best = None
        if costmap is not None:
            plan = self.planner.plan(costmap, (mx, my), self.goal_map)
            self._field = plan if plan.potential is not None else None
            best = plan.path if plan.ok else None
        goal_distance = math.hypot(self.goal_map[0] - mx, self.goal_map[1] - my)
        remaining = path_length(nav_plan, mx, my)
        rec = {"t": round(float(t), 3), "x": float(true_pose[0]), "y": float(true_pose[1]), "map_x": mx,
               "map_y": my, "localisation_error": loc_error, "status": str(status), "nav_reason": nav_reason,
               "collisions": int(collisions), "driven": float(driven), "goal_distance": goal_distance,
               "plan_length": remaining, "rise": rise}
        self.records.append(rec)
        self._last_xy = (mx, my)
        detour = remaining - goal_distance
        if grid is not None and (self.snapshot is None or (math.isfinite(detour) and
                                                           not detour <= self.snapshot.detour)):
            self.snapshot = Snapshot(len(self.records) - 1, grid,
                                     None if nav_plan is None else np.array(nav_plan, dtype=np.float64),
                                     None if best is None else np.array(best, dtype=np.float64),
                                     detour if math.isfinite(detour) else -math.inf)
        return rec

    def finish(self, costmap) -> None:
        """The episode ended: the hindsight plan, the map frame's origin (the start) to the goal on the
        last costmap, gives the reference length."""
        if costmap is None:
            return
        plan = self.planner.plan(costmap, (0.0, 0.0), self.goal_map)
        self.reference_length = plan.length if plan.ok else math.nan


# --- the criteria ----------------------------------------------------------------------------------

def longest_still(records: Sequence[dict], distance: float) -> tuple[float, int]:
    """(seconds, index of its first record) of the longest spell the true position stayed within
    ``distance`` of where the spell began."""
    best, best_i, anchor = 0.0, 0, 0
    for i, r in enumerate(records):
        a = records[anchor]
        if math.hypot(r["x"] - a["x"], r["y"] - a["y"]) > distance:
            anchor = i
            continue
        if r["t"] - a["t"] > best:
            best, best_i = r["t"] - a["t"], anchor
    return best, best_i


def longest_rise(records: Sequence[dict], step_rise: float) -> tuple[float, int, int]:
    """(total rise, first index, last index) of the consecutive records each with ``rise`` above
    ``step_rise``, the run with the largest total (0, -1, -1: none)."""
    best, run, first = (0.0, -1, -1), 0.0, -1
    for i, r in enumerate(records):
        rise = r.get("rise", math.nan)
        if rise is not None and math.isfinite(rise) and rise > step_rise:
            if first < 0:
                first, run = i, 0.0
            run += rise
            if run > best[0]:
                best = (run, first, i)
        else:
            first = -1
    return best


@dataclass
class Diagnosis:
    reason: str
    detail: str = ""
    facts: dict = field(default_factory=dict)

    def as_dict(self) -> dict:
        return {"reason": self.reason, "detail": self.detail, **self.facts}


def _num(v, default=math.nan) -> float:
    try:
        return float(v)
    except (TypeError, ValueError):
        return default


def diagnose(summary: dict, records: Sequence[dict] = (), config: Optional[DiagnosisConfig] = None,
             reference_time: float = math.nan) -> Diagnosis:
    """The episode's reason (see the module docstring) from the env's summary (``info["episode"]``) and
    its per-step records; ``reference_time`` s for ``slow`` (NaN: not judged)."""
    c = config or DiagnosisConfig()
    success = str(summary.get("success")) == "True"
    nav_reason = str(summary.get("nav_reason") or "")
    collisions = int(_num(summary.get("collisions"), 0))
    sim_time = _num(summary.get("sim_time"))
    last = records[-1] if records else {}
    still_s, still_i = longest_still(records, c.still_distance) if records else (0.0, 0)
    rise, r0, r1 = longest_rise(records, c.step_rise) if records else (0.0, -1, -1)
    loc = max((r["localisation_error"] for r in records), default=0.0)
    facts = {"reference_time": reference_time, "longest_still_s": still_s, "dead_end_rise": rise,
             "max_localisation_error": loc}
    ttg = _num(summary.get("time_to_goal"))
    slow = success and math.isfinite(reference_time) and ttg > c.slow_factor * reference_time

    def at(i: int) -> str:
        r = records[i]
        return f"t={r['t']:.0f} s at ({r['x']:.1f}, {r['y']:.1f})"

    def out(reason: str, detail: str) -> Diagnosis:
        return Diagnosis(reason, detail, facts)

    if collisions > 0:
        first = next((i for i, r in enumerate(records) if r["collisions"] > 0), None)
        return out("collision", f"{collisions} collision(s)" + (f", the first {at(first)}" if first is not None
                                                                else ""))
    if success and not slow:
        return out("ok", "")
    if not success and (loc > c.localisation_error or last.get("status") == "SUCCEEDED"):
        i = max(range(len(records)), key=lambda k: records[k]["localisation_error"]) if records else None
        return out("lost_localisation", f"the SLAM pose was up to {loc:.2f} m off the true pose"
                   + (f" ({at(i)})" if i is not None else "")
                   + ("; the navigator reported the goal reached" if last.get("status") == "SUCCEEDED" else ""))
    if rise >= c.dead_end_rise:
        driven = records[r1]["driven"] - records[r0 - 1]["driven"] if r0 > 0 else records[r1]["driven"]
        return out("known_dead_end", f"drove {driven:.1f} m away from the goal on the map it held (plan "
                   f"distance +{rise:.1f} m, t={records[r0]['t']:.0f}-{records[r1]['t']:.0f} s)")
    gave_up = nav_reason.startswith("stuck") or nav_reason.startswith("no progress")
    if (not success and gave_up) or still_s >= c.still_time:
        detail = nav_reason if gave_up and not success else ""
        if still_s >= c.still_time:
            detail += ("; " if detail else "") + f"did not move for {still_s:.0f} s from {at(still_i)}"
        return out("stuck", detail)
    if success:
        return out("slow", f"{ttg:.0f} s to the goal, over {c.slow_factor:g} x the reference {reference_time:.0f} s")
    if last.get("status") == "NO_PATH":
        return out("no_path", nav_reason)
    if not summary.get("nav_failed") or str(summary.get("nav_failed")) == "False":
        gd = _num(summary.get("final_goal_distance"))
        return out("timeout", f"{gd:.1f} m from the goal after {sim_time:.0f} s")
    return out("failed", nav_reason)


# --- the picture -----------------------------------------------------------------------------------

UNKNOWN_GREY = 170
PLAN_RGB, BEST_RGB, PATH_RGB, LATER_RGB = (30, 90, 255), (0, 170, 0), (220, 0, 0), (250, 170, 170)
GOAL_RGB, ROBOT_RGB = (200, 0, 200), (255, 140, 0)


def map_image(grid) -> np.ndarray:
    """(H, W, 3) uint8 of an occupancy grid, row 0 at the top (y up): free white, occupied black,
    unknown grey."""
    data = np.asarray(grid.data, dtype=np.int16)
    grey = np.where(data < 0, UNKNOWN_GREY, 255 - np.clip(data, 0, 100) * 255 // 100).astype(np.uint8)
    return np.repeat(grey[::-1, :, None], 3, axis=2).copy()


def render_episode(snapshot: Snapshot, records: Sequence[dict], goal_map: Sequence[float], title: str = "",
                   margin: int = 20, min_size: int = 300) -> np.ndarray:
    """The picture of an episode: the fused map at the snapshot, the navigator's global plan then
    (blue), the plan on that map (green, where it differs), the robot's path so far (red) and after
    (pink), the robot then (orange) and the goal (magenta); ``title`` on a strip above. Cropped to the
    known cells, the path and the goal, ``margin`` cells more; scaled up to ``min_size`` pixels."""
    import cv2
    grid = snapshot.grid
    res, ox, oy = grid.resolution, grid.origin_x, grid.origin_y
    h, w = grid.data.shape
    img = map_image(grid)

    def px(xy) -> np.ndarray:
        xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        return np.column_stack([(xy[:, 0] - ox) / res, h - 1 - (xy[:, 1] - oy) / res])

    path = np.asarray([(r["map_x"], r["map_y"]) for r in records], dtype=np.float64).reshape(-1, 2)
    known = np.argwhere(grid.data[::-1] >= 0)
    pts = [px(path), px(goal_map)] + ([known[:, ::-1].astype(np.float64)] if len(known) else [])
    allp = np.vstack(pts)
    c0, r0 = np.floor(allp.min(axis=0)).astype(int) - margin
    c1, r1 = np.ceil(allp.max(axis=0)).astype(int) + margin
    # pad the canvas so points outside the grid are still drawn
    pad_l, pad_t = max(0, -c0), max(0, -r0)
    pad_r, pad_b = max(0, c1 - (w - 1)), max(0, r1 - (h - 1))
    img = np.pad(img, ((pad_t, pad_b), (pad_l, pad_r), (0, 0)), constant_values=UNKNOWN_GREY)
    c0, c1, r0, r1 = c0 + pad_l, c1 + pad_l, r0 + pad_t, r1 + pad_t
    scale = max(1, int(math.ceil(min_size / max(1, min(c1 - c0 + 1, r1 - r0 + 1)))))
    scale = min(scale, 4)
    img = np.ascontiguousarray(img[r0:r1 + 1, c0:c1 + 1].repeat(scale, 0).repeat(scale, 1))
    shift = np.array([pad_l - c0, pad_t - r0], dtype=np.float64)

    def canvas(xy) -> np.ndarray:
        return np.round((px(xy) + shift + 0.5) * scale).astype(np.int32)

    k = snapshot.step
    thick = max(1, scale)
    if len(path) > k + 1:
        cv2.polylines(img, [canvas(path[k:])], False, LATER_RGB, thick)
    if k >= 1:
        cv2.polylines(img, [canvas(path[:k + 1])], False, PATH_RGB, thick)
    if snapshot.best is not None and len(snapshot.best) > 1:
        cv2.polylines(img, [canvas(snapshot.best)], False, BEST_RGB, thick)
    if snapshot.plan is not None and len(snapshot.plan) > 1:
        cv2.polylines(img, [canvas(snapshot.plan)], False, PLAN_RGB, thick)
    if len(path):
        cv2.circle(img, tuple(int(v) for v in canvas(path[min(k, len(path) - 1)])[0]), 3 * thick, ROBOT_RGB, -1)
    gx, gy = canvas(goal_map)[0]
    cv2.drawMarker(img, (int(gx), int(gy)), GOAL_RGB, cv2.MARKER_STAR, 6 * thick, thick)
    if title:
        strip = np.full((18, img.shape[1], 3), 255, dtype=np.uint8)
        cv2.putText(strip, title, (3, 13), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (0, 0, 0), 1, cv2.LINE_AA)
        img = np.vstack([strip, img])
    return img
