"""``rosrun offload_nav slam_log LOG_OR_BAG --out DIR``: the map of a whole recorded log, offline.

    slam_log aces.clf.bz2 --method graph --out /tmp/aces [--relations aces.relations]
    slam_log aces.bag --out /tmp/aces_bag [--scan-topic /scan] [--odom-frame odom] [--base-frame base_link]

Every scan of a CARMEN log (.clf / .log, plain, .bz2 or .gz) or a rosbag (a LaserScan topic and tf
odom -> base_link, as ``log2bag`` writes) goes through the SLAM core in order, none dropped, as fast as
the core runs (no ROS graph, no clock). A file is taken as a bag when it starts as one. Written to DIR,
each file atomically:

``map.pgm``, ``map.yaml``  the map as map_server reads it (``map_saver``'s trinary image)
``map.png``                the map (free white, occupied black, unknown grey) with the trajectory in red
``trajectory.txt``         one line per scan: ``stamp x y yaw`` (s, m, m, rad; the base in the map frame;
                           graph: at the final optimised keyframes)
``summary.txt``            ``key: value`` lines: input, method, scans, timing, and the score if any

With ``--relations`` (ground truth, Kuemmerle et al. 2009, as the datasets ship it) the trajectory is
scored and ``trans_error_m: X`` and ``rot_error_deg: Y`` are printed. Progress goes to stderr.
"""
from __future__ import annotations

import argparse
import io
import math
import os
import sys
import time
from pathlib import Path
from typing import Optional

import numpy as np

from offload_nav.core.file_io import write_text_atomic
from offload_nav.core.map_io import save_map
from offload_nav.core.params import ConfigError
from offload_nav.core.png import write_png
from offload_nav.slam.grid_slam import METHODS, SlamConfig
from offload_nav.slam.metric import read_relations
from offload_nav.slam.offline import (DEFAULT_BASE_FRAME, DEFAULT_ODOM_FRAME, BagSource, LogSource, SourceError,
                                      is_bag, map_image, run_slam, score_run)

PROG = "slam_log"
PROGRESS_PERCENT = 5
"""A progress line every this many percent of the scans."""
WARNINGS_SHOWN = 5
"""The reader's warnings (malformed lines) printed one by one; the rest are counted."""


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog=PROG, description=__doc__.split("\n\n")[0].split("``: ", 1)[1],
                                epilog=__doc__.split("\n\n", 1)[1], formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("input", metavar="LOG_OR_BAG",
                   help="a CARMEN log (.clf / .log, plain, .bz2 or .gz) or a rosbag with a LaserScan topic")
    p.add_argument("--out", required=True, metavar="DIR", type=Path,
                   help="folder for map.pgm / map.yaml / map.png / trajectory.txt / summary.txt (created)")
    p.add_argument("--method", choices=METHODS, default="graph",
                   help="SLAM back-end (default graph: loop closures, the best on real logs)")
    p.add_argument("--relations", metavar="FILE", type=Path, default=None,
                   help="ground-truth relations (t1 t2 x y z roll pitch yaw a line): score the trajectory")
    p.add_argument("--ini", metavar="FILE", default="",
                   help="the method's options (MRPT .ini); default: the shipped config/slam_<method>.ini")
    p.add_argument("--max-scans", type=int, default=None, metavar="N",
                   help="map only the first N scans (default: every scan)")
    p.add_argument("--quiet", action="store_true", help="no progress lines on stderr (errors still go there)")
    log = p.add_argument_group("CARMEN logs")
    log.add_argument("--laser", choices=("front", "rear"), default="front",
                     help="front: FLASER / ROBOTLASER1 lines; rear: RLASER / ROBOTLASER2")
    log.add_argument("--range-max", type=float, default=None, metavar="R",
                     help="the laser's maximum range, m (default: ROBOTLASER1's own, else the log's "
                          "robot_<laser>_laser_max PARAM, else the largest reading)")
    bag = p.add_argument_group("rosbags")
    bag.add_argument("--scan-topic", default=None, metavar="TOPIC",
                     help="the sensor_msgs/LaserScan topic (default: the bag's only one)")
    bag.add_argument("--odom-frame", default=DEFAULT_ODOM_FRAME, metavar="FRAME",
                     help=f"odometry frame of the tf that gives the robot's odometry (default {DEFAULT_ODOM_FRAME})")
    bag.add_argument("--base-frame", default=DEFAULT_BASE_FRAME, metavar="FRAME",
                     help=f"robot base frame: odometry is tf odom -> this, the laser mount tf this -> the "
                          f"scans' frame (default {DEFAULT_BASE_FRAME})")
    return p


def parse_args(argv=None):
    p = build_parser()
    args = p.parse_args(argv)
    if args.max_scans is not None and args.max_scans < 1:
        p.error(f"--max-scans: at least 1, got {args.max_scans}")
    if args.range_max is not None and not (math.isfinite(args.range_max) and args.range_max > 0):
        p.error(f"--range-max: a positive number of metres, got {args.range_max}")
    return args


def open_source(path: str | Path, *, laser: str = "front", range_max: Optional[float] = None,
                scan_topic: Optional[str] = None, odom_frame: str = DEFAULT_ODOM_FRAME,
                base_frame: str = DEFAULT_BASE_FRAME, max_scans: Optional[int] = None):
    """A :class:`BagSource` if ``path`` starts as a rosbag, else a :class:`LogSource`; SourceError naming the
    file if it is missing or unreadable. rosbag is imported only for a bag: a log needs no ROS."""
    p = Path(path)
    if not p.exists():
        raise SourceError(f"{p}: no such file")
    if p.is_dir():
        raise SourceError(f"{p}: is a folder, not a log or a bag")
    try:
        bag = is_bag(p)
    except OSError as exc:
        raise SourceError(f"{p}: cannot read: {exc.strerror or exc}") from None
    if not bag:
        return LogSource.read(p, laser=laser, range_max=range_max, max_scans=max_scans)
    try:
        import rosbag
    except ImportError as exc:
        raise SourceError(f"{p}: reading a bag needs the rosbag Python API (Debian's python3-rosbag; source "
                          f"env.sh): {exc}") from None
    try:
        opened = rosbag.Bag(str(p), "r")
    except (rosbag.ROSBagException, OSError, ValueError) as exc:
        raise SourceError(f"{p}: not a readable bag: {exc}") from None
    try:
        return BagSource(opened, p, scan_topic=scan_topic, odom_frame=odom_frame, base_frame=base_frame,
                         max_scans=max_scans)
    except BaseException:
        opened.close()
        raise


def say(msg: str) -> None:
    print(f"{PROG}: {msg}", file=sys.stderr, flush=True)


class ProgressLines:
    """A stderr line every PROGRESS_PERCENT of the scans: done, scans per second, time left."""

    def __init__(self):
        self.next_percent = PROGRESS_PERCENT

    def __call__(self, done: int, total: int, elapsed: float) -> None:
        percent = 100.0 * done / total
        if percent < self.next_percent or done == total:
            return
        while self.next_percent <= percent:
            self.next_percent += PROGRESS_PERCENT
        rate = done / elapsed if elapsed > 0 else float("inf")
        eta = (total - done) / rate if rate > 0 else float("nan")
        say(f"{percent:3.0f}% {done}/{total} scans, {rate:.0f} scans/s, ETA {eta:.0f} s")


def trajectory_text(traj: np.ndarray) -> str:
    buf = io.StringIO()
    buf.write("# stamp x y yaw (s, m, m, rad): the robot base in the map frame, one line per scan\n")
    for stamp, x, y, yaw in traj:
        buf.write(f"{stamp:.9f} {x:.6f} {y:.6f} {yaw:.6f}\n")
    return buf.getvalue()


def check_out_dir(out: Path) -> None:
    """Creates ``out`` and makes sure files can be written there, before minutes of mapping."""
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise SourceError(f"{out}: cannot create the output folder: {exc.strerror or exc}") from None
    if not out.is_dir() or not os.access(out, os.W_OK | os.X_OK):
        raise SourceError(f"{out}: the output folder is not writable")


def main(argv=None) -> int:
    args = parse_args(argv)
    try:
        relations = None
        if args.relations is not None:
            try:
                relations = read_relations(args.relations)
            except OSError as exc:
                raise SourceError(f"{args.relations}: cannot read the relations: {exc.strerror or exc}") from None
        config = SlamConfig(method=args.method, ini=args.ini)
        if not config.ini_path().is_file():
            raise SourceError(f"{config.ini_path()}: no such ini file (--ini)")
        check_out_dir(args.out)
        if not args.quiet:
            say(f"reading {args.input}")
        source = open_source(args.input, laser=args.laser, range_max=args.range_max, scan_topic=args.scan_topic,
                             odom_frame=args.odom_frame, base_frame=args.base_frame, max_scans=args.max_scans)
    except (SourceError, ConfigError, ValueError) as exc:   # read_relations' errors are ValueErrors naming the file
        say(f"error: {exc}")
        return 1
    for w in source.warnings[:WARNINGS_SHOWN]:
        say(f"warning: {w}")
    if len(source.warnings) > WARNINGS_SHOWN:
        say(f"warning: ... and {len(source.warnings) - WARNINGS_SHOWN} more")
    lx, ly, lyaw = source.laser_in_base
    what = f"topic {source.scan_topic}" if isinstance(source, BagSource) else "log"
    if not args.quiet:
        say(f"{args.input}: {len(source)} scans ({what}), laser mount x {lx:.3f} y {ly:.3f} yaw {lyaw:.3f}; "
            f"method {args.method}")
    t0 = time.perf_counter()
    # a bag can turn out corrupt past its index, and a malformed scan is refused by the core: both name
    # the input instead of ending in a traceback
    read_errors = (ValueError, OSError)
    if isinstance(source, BagSource):
        import rosbag
        read_errors += (rosbag.ROSBagException,)
    try:
        run = run_slam(source, config, progress=None if args.quiet else ProgressLines())
    except SourceError as exc:
        say(f"error: {exc}")
        return 1
    except read_errors as exc:
        say(f"error: {args.input}: {exc}")
        return 1
    except KeyboardInterrupt:
        say(f"interrupted: nothing written to {args.out}")
        return 130
    finally:
        if isinstance(source, BagSource):
            source.close()
    for note in run.skip_notes:
        say(f"warning: {note}")
    if run.skipped:
        say(f"warning: {run.skipped} scan(s) skipped in all (malformed, or no odometry at their stamp)")
    summary = {"input": str(args.input), "method": args.method, "scans": run.scans, "skipped": run.skipped,
               "wall_s": round(time.perf_counter() - t0, 2), "ms_per_scan": round(run.ms_per_scan, 3),
               "keyframes": run.slam.n_keyframes, "loop_edges": run.slam.n_loop_edges,
               "laser_mount": f"{lx:.4f} {ly:.4f} {lyaw:.4f}"}
    score, score_error = None, None
    if relations is not None:
        try:
            score = score_run(run, relations)
        except ValueError as exc:     # relations of another log: the map is still worth writing
            score_error = f"{args.relations}: {exc}"
    if score is not None:
        summary.update(relations=str(args.relations), relations_scored=score.n, relations_missing=score.missing,
                       trans_error_m=f"{score.trans_mean:.4f}", trans_std_m=f"{score.trans_std:.4f}",
                       rot_error_deg=f"{score.rot_mean_deg:.3f}", rot_std_deg=f"{score.rot_std_deg:.3f}")
    out = args.out
    try:
        pgm, yaml_path = save_map(run.occupancy(), out / "map")
        write_png(out / "map.png", map_image(run.grid(), run.trajectory))
        write_text_atomic(out / "trajectory.txt", trajectory_text(run.trajectory))
        write_text_atomic(out / "summary.txt", "".join(f"{k}: {v}\n" for k, v in summary.items()))
    except OSError as exc:
        say(f"error: cannot write to {out}: {exc}")
        return 1
    print(f"{PROG}: {run.scans} scans ({args.method}) in {summary['wall_s']:.1f} s, {run.ms_per_scan:.2f} ms per "
          f"scan, {run.slam.n_keyframes} keyframes, {run.slam.n_loop_edges} loop edges"
          + (f", {run.skipped} skipped" if run.skipped else ""))
    print(f"{PROG}: wrote {yaml_path}, {pgm.name}, map.png, trajectory.txt, summary.txt in {out}")
    if score_error is not None:
        say(f"error: {score_error}")
        return 1
    if score is not None:
        print(f"relations_scored: {score.n}" + (f" ({score.missing} without a pose)" if score.missing else ""))
        print(f"trans_error_m: {score.trans_mean:.4f}")
        print(f"rot_error_deg: {score.rot_mean_deg:.3f}")
    return 0
