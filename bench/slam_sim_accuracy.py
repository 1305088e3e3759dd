#!/usr/bin/env python3
"""SLAM trajectory error in the scenario worlds: the simulator's ground truth, every method,
the robot's 1.2 m scans and the cloud's 12 m scans.

Per scenario world (the five YAML worlds of worlds/) the reactive wanderer drives --scans scans (10 Hz, 720 beams, 1 m/s) and the
drive is recorded once; then every method maps it on 1.2 m clipped scans and on the full 12 m scans.
Error = mean distance between the SLAM trajectory (every scan's pose, GridSlam.trajectory(): for the
graph method at the final optimised keyframes) and the true base pose, both expressed relative to
their first pose; odometry's error is the same figure for the raw wheel odometry.

Figures: <world>_odom_err_m, <world>_<method>_<range>_err_m and _ms_per_scan (range 1p2m / 12m).
--min-match-range-cells N overrides the inis' min_match_range_cells (30, the default: scans whose range_max is
within 30 cells are not matched; 0: match every scan) to measure off / on on the same drives.
Usage: python bench/slam_sim_accuracy.py [--worlds dead_end.yaml,office.yaml] [--scans 600]
"""
import argparse
import math
import re
import tempfile
import time
from pathlib import Path

import numpy as np

from _common import pin_to_one_core, report
from _drive import record_drive

from offload_nav.core.scan import clip_ranges
from offload_nav.slam.grid_slam import METHODS, GridSlam, SlamConfig

RANGES = {"1p2m": 1.2, "12m": 12.0}
SCENARIO_WORLDS = "cylinders.yaml,dead_end.yaml,office.yaml,open_room.yaml,out_of_range.yaml"


def say(msg: str) -> None:
    print(f"[slam_sim_accuracy] {msg}", flush=True)


def relative_xy(poses: np.ndarray) -> np.ndarray:
    """(N, 2) positions of `poses` (x, y, yaw rows) in the frame of the first one."""
    x0, y0, t0 = poses[0]
    c, s = math.cos(-t0), math.sin(-t0)
    dx, dy = poses[:, 0] - x0, poses[:, 1] - y0
    return np.stack([c * dx - s * dy, s * dx + c * dy], axis=1)


def mean_error(estimate: np.ndarray, truth: np.ndarray) -> float:
    return float(np.mean(np.linalg.norm(relative_xy(estimate) - relative_xy(truth), axis=1)))


def ini_override(method: str, min_match_range_cells: float | None) -> str:
    """An ini path: the package's slam_<method>.ini, with min_match_range_cells replaced if given."""
    if min_match_range_cells is None:
        return ""
    path = SlamConfig(method=method).ini_path()
    text, n = re.subn(r"^min_match_range_cells = .*$", f"min_match_range_cells = {min_match_range_cells:g}",
                      path.read_text(), flags=re.M)
    if n != 1:
        raise SystemExit(f"{path}: expected one 'min_match_range_cells = ' line, found {n}")
    tmp = tempfile.NamedTemporaryFile("w", suffix=".ini", delete=False)
    tmp.write(text)
    tmp.close()
    return tmp.name


def run_method(drive: dict, method: str, max_range: float, ini: str) -> tuple[float, float]:
    lx, ly, lz, lyaw = drive["laser"]
    slam = GridSlam(SlamConfig(method=method, ini=ini, laser_x=lx, laser_y=ly, laser_z=lz, laser_yaw=lyaw))
    angle_min, inc, rmin, rmax_sensor = (drive["angle_min"], drive["angle_increment"], drive["range_min"],
                                         drive["range_max"])
    rmax = min(max_range, rmax_sensor)
    spent = 0.0
    for ranges, stamp, odom, _ in drive["scans"]:
        r = clip_ranges(ranges, rmax) if rmax < rmax_sensor else ranges
        t0 = time.perf_counter()
        slam.process(r, angle_min, inc, rmin, rmax, odom, stamp)
        spent += time.perf_counter() - t0
    truth = np.array([t for *_, t in drive["scans"]], dtype=float)
    estimate = slam.trajectory()[:, 1:4]
    return mean_error(estimate, truth), spent / len(drive["scans"]) * 1e3


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--worlds", default=SCENARIO_WORLDS, help="comma-separated world files")
    ap.add_argument("--methods", default=",".join(METHODS), help=f"comma-separated, of {METHODS}")
    ap.add_argument("--scans", type=int, default=600, help="scans per drive (10 Hz)")
    ap.add_argument("--min-match-range-cells", type=float, default=None,
                    help="override the inis' min_match_range_cells (0: match every scan)")
    ap.add_argument("--name", default="slam_sim_accuracy", help="results file bench/results/<name>.txt")
    args = ap.parse_args()
    core = pin_to_one_core()
    figures, notes = {}, [f"one core ({core}); {args.scans} scans per drive at 10 Hz, 720 beams; "
                          f"min_match_range_cells {'from the inis' if args.min_match_range_cells is None else args.min_match_range_cells}"]
    for world in args.worlds.split(","):
        say(f"{world}: recording {args.scans} scans")
        drive = record_drive(world, args.scans)
        name = Path(world).stem
        truth = np.array([t for *_, t in drive["scans"]], dtype=float)
        odom = np.array([o for _, _, o, _ in drive["scans"]], dtype=float)
        figures[f"{name}_odom_err_m"] = round(mean_error(odom, truth), 4)
        for method in args.methods.split(","):
            ini = ini_override(method, args.min_match_range_cells)
            for tag, rng in RANGES.items():
                err, ms = run_method(drive, method, rng, ini)
                figures[f"{name}_{method}_{tag}_err_m"] = round(err, 4)
                figures[f"{name}_{method}_{tag}_ms_per_scan"] = round(ms, 3)
                say(f"{name} {method} {tag}: error {err:.3f} m (odometry {figures[f'{name}_odom_err_m']:.3f}), "
                    f"{ms:.3f} ms/scan")
    report(args.name, figures, notes)


if __name__ == "__main__":
    main()
