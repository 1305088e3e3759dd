"""The one-screen report of a mission (the full-system demo) and the final map with the trajectory.

ROS-free: the ``mission`` node collects the numbers from topics and calls these.
"""
from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Optional, Sequence

import numpy as np

from offload_nav.core.file_io import write_bytes_atomic
from offload_nav.core.grid import Grid

ROBOT_COLOR = (30, 120, 255)    # BGR-free RGB tuples for matplotlib-less rendering
CLOUD_COLOR = (255, 140, 0)


@dataclass
class MissionReport:
    world: str
    policy: str
    reached: bool                       # navigator succeeded and the true pose is within success_radius
    navigator_result: str
    time_to_goal: float                 # sim s from the goal to the result (nan if not reached)
    elapsed: float                      # sim s
    path_length: float                  # m, true
    final_goal_distance: float          # m, true
    collisions: int
    cloud_queries: int                  # decisions to query the cloud
    decisions: int
    bytes_up: int
    bytes_down: int
    scan_computation: float             # range x beams processed, robot and cloud
    energy_j: float
    notes: list = field(default_factory=list)

    def text(self) -> str:
        ok = "REACHED" if self.reached else "NOT REACHED"
        lines = [
            f"offload_nav mission report: world {self.world}, policy {self.policy}",
            f"  result            {ok} (navigator: {self.navigator_result}; true distance to goal "
            f"{self.final_goal_distance:.2f} m)",
            f"  time to goal      {self.time_to_goal:.1f} s sim" if self.reached else
            f"  time elapsed      {self.elapsed:.1f} s sim",
            f"  path length       {self.path_length:.1f} m",
            f"  collisions        {self.collisions}",
            f"  cloud queries     {self.cloud_queries} of {self.decisions} decisions",
            f"  bytes offloaded   {self.bytes_up + self.bytes_down:,} ({self.bytes_up:,} up, {self.bytes_down:,} down)",
            f"  scan computation  {self.scan_computation:,.0f} m x beams",
            f"  energy (model)    {self.energy_j:.0f} J",
        ]
        lines += [f"  note: {n}" for n in self.notes]
        return "\n".join(lines)


def render_map(grid: Grid, trajectory: Sequence[tuple[float, float, int]], start: Optional[tuple] = None,
               goal: Optional[tuple] = None, scale: int = 2) -> np.ndarray:
    """RGB image (rows top = +y) of the grid: unknown grey, free white, occupied black; the trajectory
    (map frame x, y, action) in blue (robot) / orange (cloud)."""
    import cv2
    d = grid.data.astype(np.int16)
    img = np.full(d.shape + (3,), 160, np.uint8)
    known = d >= 0
    shade = (255 - np.clip(d, 0, 100) * 255 // 100).astype(np.uint8)
    img[known] = shade[known][:, None]
    img = np.flipud(img).copy()
    if scale > 1:
        img = cv2.resize(img, (img.shape[1] * scale, img.shape[0] * scale), interpolation=cv2.INTER_NEAREST)

    def px(x, y):
        c = (x - grid.origin_x) / grid.resolution * scale
        r = (grid.height - (y - grid.origin_y) / grid.resolution) * scale
        return int(round(c)), int(round(r))

    for (x0, y0, a0), (x1, y1, _) in zip(trajectory[:-1], trajectory[1:]):
        cv2.line(img, px(x0, y0), px(x1, y1), CLOUD_COLOR if a0 == 1 else ROBOT_COLOR, 2, cv2.LINE_AA)
    if start is not None:
        cv2.rectangle(img, tuple(v - 4 for v in px(*start[:2])), tuple(v + 4 for v in px(*start[:2])), (0, 0, 255), -1)
    if goal is not None:
        cv2.drawMarker(img, px(*goal[:2]), (0, 170, 0), cv2.MARKER_STAR, 16, 2)
    return img


def save_report(out_dir: Path, report: MissionReport, grid: Optional[Grid],
                trajectory: Sequence[tuple[float, float, int]], start=None, goal=None) -> list[Path]:
    """Writes report.txt, report.json and (with a map) map.png, each atomically; returns the paths."""
    import cv2
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = [out_dir / "report.txt", out_dir / "report.json"]
    write_bytes_atomic(paths[0], (report.text() + "\n").encode())
    d = asdict(report)
    d = {k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in d.items()}
    write_bytes_atomic(paths[1], json.dumps(d, indent=2).encode())
    if grid is not None and grid.size:
        img = render_map(grid, trajectory, start, goal)
        ok, png = cv2.imencode(".png", cv2.cvtColor(img, cv2.COLOR_RGB2BGR))
        if ok:
            paths.append(out_dir / "map.png")
            write_bytes_atomic(paths[-1], png.tobytes())
    return paths
