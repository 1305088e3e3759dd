#!/usr/bin/env python3
"""SLAM accuracy on real logs: every method on ACES and fr079, scored with the relations metric.

For each dataset (a CARMEN log and its ground-truth ``.relations``, Kuemmerle et al. 2009) and each method
of offload_nav.slam.grid_slam.METHODS, ONE configuration runs over the whole log: the SlamConfig defaults with only
laser_x / laser_y / laser_yaw set from the log's laser mount (no per-dataset settings). The trajectory
(GridSlam.trajectory(): for graph the latest optimised poses) is scored against the relations (mean and
std of the translational error, mean absolute rotational error); raw odometry is scored the same way.
ms_per_scan = wall time of all GridSlam.process calls / scans, on one core. The figures sit beside the
reference figures of the datasets' README (raw odometry, scan matching, gmapping, graph mapping,
Cartographer) and the targets: every method beats odometry and scan matching, best <= gmapping, aim below
Cartographer, best <= 10 ms per scan.

The best run's map of each dataset is written as a PNG (known free white, occupied black, unknown grey,
trajectory red, y up, cropped to the known area). The logs go through offload_nav.slam.offline, as the
``slam_log`` command runs them.

Datasets: the package's data/slam, or $OFFLOAD_NAV_DATASETS (as the tests find them).
Usage: python bench/slam_accuracy.py [--datasets aces fr079] [--methods icp rbpf graph] [--max-scans N]
                                     [--png DIR]
With --max-scans only the relations inside the slice are scored (their count is reported); the
reference figures are for whole logs. Exit status 1 if a method raised (the others are still reported).
"""
import argparse
import math
import os
import sys
import time
import traceback
from pathlib import Path

import numpy as np

from _common import RESULTS, ROOT, pin_to_one_core, report

from offload_nav.core.paths import slam_datasets
from offload_nav.core.file_io import write_text_atomic
from offload_nav.core.png import write_png
from offload_nav.slam.grid_slam import METHODS, SlamConfig
from offload_nav.slam.metric import read_relations, score
from offload_nav.slam.offline import LogSource, map_image, run_slam, trajectory_mapping

DATASETS = ("aces", "fr079")
PROGRESS_EVERY = 1000          # scans between progress lines (stderr)
MATCH_TOL = 1e-4               # s: a relation's stamp matches a scan's within this (as slam_metric.score)
MS_TARGET = 10.0

# The datasets README's table (mean translational error, m): Kuemmerle et al. 2009; Hess et al. 2016.
REFERENCE = {
    "aces": {"raw odometry": 0.549, "scan matching": 0.173, "gmapping": 0.060, "graph mapping": 0.044,
             "Cartographer": 0.0375},
    "fr079": {"raw odometry": 6.51, "scan matching": 0.258, "gmapping": 0.061, "graph mapping": 0.056,
              "Cartographer": 0.0452},
}
REFERENCE_SOURCES = {"raw odometry": "datasets README", "scan matching": "Kuemmerle 2009",
                     "gmapping": "Kuemmerle 2009", "graph mapping": "Kuemmerle 2009",
                     "Cartographer": "Hess 2016"}
LABEL = {"aces": "ACES", "fr079": "fr079"}


def say(msg: str) -> None:
    print(f"[slam_accuracy] {msg}", file=sys.stderr, flush=True)


def datasets_dir() -> Path:
    """The package's data/slam, or $OFFLOAD_NAV_DATASETS (as the tests find them)."""
    try:
        return slam_datasets()
    except FileNotFoundError as exc:
        raise SystemExit(f"slam_accuracy: {exc}")


def relations_inside(relations: list, stamps: np.ndarray) -> list:
    """The relations whose two stamps are scans of the (possibly sliced) log."""
    def has(t: float) -> bool:
        i = int(np.searchsorted(stamps, t))
        return any(0 <= j < len(stamps) and abs(stamps[j] - t) <= MATCH_TOL for j in (i - 1, i))
    return [r for r in relations if has(r.t1) and has(r.t2)]


def run_method(method: str, source: LogSource, label: str) -> dict:
    def progress(i: int, n: int, elapsed: float) -> None:
        if i % PROGRESS_EVERY == 0 and i < n:
            say(f"  {label} {method}: {i}/{n} scans, {elapsed:.1f} s")

    run = run_slam(source, SlamConfig(method=method), progress)
    # the grid snapshot, not the SLAM itself, is kept for the picture (an rbpf's particles are large)
    return dict(traj=run.trajectory, process_s=run.process_s, wall_s=run.wall_s, ms_per_scan=run.ms_per_scan,
                loop_edges=run.slam.n_loop_edges, keyframes=run.slam.n_keyframes, grid=run.grid())


# --- the table and the targets -------------------------------------------------------------------------
def fmt(v, digits: int = 4) -> str:
    return "n/a" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{v:.{digits}f}"


def table(datasets: list, methods: list, res: dict) -> list[str]:
    head = "| trans error, m (rot, deg; ms/scan) | " + " | ".join(LABEL[d] for d in datasets) + " |"
    lines = [head, "|---|" + "---|" * len(datasets)]
    for ref, src in REFERENCE_SOURCES.items():
        lines.append(f"| {ref} ({src}) | " + " | ".join(fmt(REFERENCE[d][ref]) for d in datasets) + " |")
    cells = []
    for d in datasets:
        o = res[d]["odometry"]
        cells.append(f"{fmt(o['trans'])} ({fmt(o['rot'], 2)})")
    lines.append("| **ours: raw odometry** | " + " | ".join(cells) + " |")
    for m in methods:
        cells = []
        for d in datasets:
            r = res[d].get(m)
            if r is None or "error" in r:
                cells.append("error")
            else:
                cells.append(f"{fmt(r['trans'])} ({fmt(r['rot'], 2)}; {r['ms']:.2f} ms)")
        lines.append(f"| **ours: {m}** | " + " | ".join(cells) + " |")
    return lines


def targets(d: str, methods: list, res: dict) -> list[str]:
    ref, o = REFERENCE[d], res[d]["odometry"]
    ok = {m: res[d][m] for m in methods if m in res[d] and "error" not in res[d][m]}
    out = []

    def verdict(met: bool) -> str:
        return "MET" if met else "NOT MET"

    failed = [m for m in methods if m not in ok]
    beats = {m: r["trans"] < o["trans"] and r["trans"] < ref["scan matching"] for m, r in ok.items()}
    detail = ", ".join(f"{m} {fmt(r['trans'])}" for m, r in ok.items())
    if failed:
        detail += f"; raised: {', '.join(failed)}"
    out.append(f"{LABEL[d]}: every method < odometry ({fmt(o['trans'])}) and < scan matching "
               f"({ref['scan matching']}): {verdict(bool(ok) and all(beats.values()) and not failed)} ({detail})")
    if not ok:
        out.append(f"{LABEL[d]}: no SLAM method ran: the other targets cannot be judged")
        return out
    best = min(ok, key=lambda m: ok[m]["trans"])
    b = ok[best]
    out.append(f"{LABEL[d]}: best ({best}, {fmt(b['trans'])}) <= gmapping ({ref['gmapping']}): "
               f"{verdict(b['trans'] <= ref['gmapping'])}")
    out.append(f"{LABEL[d]}: aim: best ({fmt(b['trans'])}) < Cartographer ({ref['Cartographer']}): "
               f"{verdict(b['trans'] < ref['Cartographer'])}")
    out.append(f"{LABEL[d]}: best ({best}) <= {MS_TARGET:g} ms per scan ({b['ms']:.2f}): "
               f"{verdict(b['ms'] <= MS_TARGET)}")
    return out


# --- main ----------------------------------------------------------------------------------------------
def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--datasets", nargs="+", default=list(DATASETS), choices=DATASETS)
    ap.add_argument("--methods", nargs="+", default=list(METHODS), choices=METHODS)
    ap.add_argument("--max-scans", type=int, default=None,
                    help="only the first N scans of each log (a quick run; relations outside are not scored)")
    ap.add_argument("--png", type=Path, default=RESULTS,
                    help="folder of the best run's map per dataset, slam_accuracy_<dataset>.png")
    args = ap.parse_args()
    if args.max_scans is not None and args.max_scans < 2:
        ap.error("--max-scans: at least 2")
    root = datasets_dir()
    t_all = time.perf_counter()
    core = pin_to_one_core()
    figures, notes, res, failed = {}, [], {}, []
    for d in args.datasets:
        log_path, rel_path = root / d / f"{d}.clf.bz2", root / d / f"{d}.relations"
        say(f"{d}: reading {log_path}{f' (first {args.max_scans} scans)' if args.max_scans else ''}")
        source = LogSource.read(log_path, max_scans=args.max_scans)
        log = source.log
        relations = read_relations(rel_path)
        stamps = np.array(sorted(s.stamp for s in log.scans))
        inside = relations_inside(relations, stamps)
        n_scans, s0 = len(log.scans), log.scans[0]
        lx, ly, lyaw = log.laser_in_base
        say(f"{d}: {n_scans} scans ({len(s0.ranges)} beams, range_max {s0.range_max:g} m), laser mount x "
            f"{lx:.3f} y {ly:.3f} yaw {lyaw:.3f}; {len(inside)} of {len(relations)} relations inside")
        notes.append(f"{d}: {n_scans} scans of {log_path.name} ({len(s0.ranges)} beams, range_max "
                     f"{s0.range_max:g} m, laser mount x {lx:.3f} y {ly:.3f} yaw {lyaw:.3f}); {len(inside)} of "
                     f"{len(relations)} relations scored"
                     + ("" if len(inside) == len(relations) else " (the others end outside the slice)"))
        figures[f"{d}_relations_scored"] = len(inside)
        res[d] = {}
        if not inside:
            say(f"{d}: no relation inside the slice: nothing to score (more --max-scans)")
            notes.append(f"{d}: no relation inside the slice: not scored")
            continue
        odo = score({s.stamp: s.odom for s in log.scans}, inside)
        res[d]["odometry"] = dict(trans=odo.trans_mean, rot=odo.rot_mean_deg)
        figures[f"{d}_odometry_trans_m"] = round(odo.trans_mean, 4)
        figures[f"{d}_odometry_rot_deg"] = round(odo.rot_mean_deg, 3)
        say(f"{d} odometry: {odo.trans_mean:.4f} +- {odo.trans_std:.4f} m, {odo.rot_mean_deg:.3f} deg")
        runs = {}
        for m in args.methods:
            say(f"{d} {m}: running over {n_scans} scans")
            try:
                run = run_method(m, source, d)
                sc = score(trajectory_mapping(run["traj"]), inside)
            except Exception as exc:  # report it and go on with the other methods
                traceback.print_exc(file=sys.stderr)
                say(f"{d} {m}: FAILED: {type(exc).__name__}: {exc}")
                notes.append(f"{d} {m}: FAILED: {type(exc).__name__}: {exc}")
                res[d][m] = {"error": str(exc)}
                failed.append(f"{d} {m}")
                for k in ("trans_m", "trans_std_m", "rot_deg", "ms_per_scan"):
                    figures[f"{d}_{m}_{k}"] = "nan"
                continue
            runs[m] = run
            res[d][m] = dict(trans=sc.trans_mean, rot=sc.rot_mean_deg, ms=run["ms_per_scan"])
            figures[f"{d}_{m}_trans_m"] = round(sc.trans_mean, 4)
            figures[f"{d}_{m}_trans_std_m"] = round(sc.trans_std, 4)
            figures[f"{d}_{m}_rot_deg"] = round(sc.rot_mean_deg, 3)
            figures[f"{d}_{m}_ms_per_scan"] = round(run["ms_per_scan"], 3)
            if m == "graph":
                figures[f"{d}_graph_loop_edges"] = run["loop_edges"]
            say(f"{d} {m}: {sc.trans_mean:.4f} +- {sc.trans_std:.4f} m, {sc.rot_mean_deg:.3f} +- "
                f"{sc.rot_std_deg:.3f} deg, {run['ms_per_scan']:.3f} ms/scan, run {run['wall_s']:.1f} s "
                f"({run['keyframes']} keyframes, {run['loop_edges']} loop edges)")
            notes.append(f"{d} {m}: run {run['wall_s']:.1f} s ({run['process_s']:.1f} s in process), "
                         f"{run['keyframes']} keyframes, {run['loop_edges']} loop edges"
                         + (f", {sc.missing} relations without a pose" if sc.missing else ""))
        if runs:
            best = min(runs, key=lambda m: res[d][m]["trans"])
            figures[f"{d}_best_trans_m"] = round(res[d][best]["trans"], 4)
            figures[f"{d}_best_method"] = best
            if args.png:
                png = args.png / f"slam_accuracy_{d}.png"
                write_png(png, map_image(runs[best]["grid"], runs[best]["traj"]))
                say(f"{d}: map of {best} written to {png}")
                notes.append(f"{d}: map of the best run ({best}) in {png}")
        else:
            figures[f"{d}_best_trans_m"] = "nan"
        del runs

    scored = [d for d in args.datasets if "odometry" in res[d]]
    if scored:
        lines = table(scored, args.methods, res)
        if args.max_scans:
            lines.append(f"(first {args.max_scans} scans only: the reference figures are for the whole logs)")
        verdicts = [t for d in scored for t in targets(d, args.methods, res)]
        md = lines + ["", "Targets:"] + ["- " + t for t in verdicts]
        write_text_atomic(RESULTS / "slam_accuracy.md", "\n".join(md) + "\n")
        print("\n".join(lines) + "\n", flush=True)
        notes += ["target " + t for t in verdicts] + [f"table: {RESULTS / 'slam_accuracy.md'}"]
    notes.append(f"one configuration for every log (SlamConfig defaults, laser mount from the log); pinned to "
                 f"core {core}; ms_per_scan = wall time of GridSlam.process / scans; trans/rot = mean "
                 f"relation error (Kuemmerle et al. 2009)")
    say(f"done in {time.perf_counter() - t_all:.0f} s")
    report("slam_accuracy", figures, notes)
    if failed:
        say(f"FAILED: {', '.join(failed)} raised (see above)")
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
