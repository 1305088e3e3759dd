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
trajectory red, y up, cropped to the known area).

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
from offload_nav.core.file_io import write_bytes_atomic, write_text_atomic
from offload_nav.slam.carmen import read_log
from offload_nav.slam.grid_slam import METHODS, GridSlam, SlamConfig
from offload_nav.slam.metric import read_relations, score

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


def run_method(method: str, log, label: str) -> dict:
    lx, ly, lyaw = log.laser_in_base
    slam = GridSlam(SlamConfig(method=method, laser_x=lx, laser_y=ly, laser_yaw=lyaw))
    n = len(log.scans)
    process_s = 0.0
    t_start = time.perf_counter()
    for i, s in enumerate(log.scans, 1):
        t0 = time.perf_counter()
        slam.process(s.ranges, s.angle_min, s.angle_increment, s.range_min, s.range_max, s.odom, s.stamp)
        process_s += time.perf_counter() - t0
        if i % PROGRESS_EVERY == 0 and i < n:
            say(f"  {label} {method}: {i}/{n} scans, {time.perf_counter() - t_start:.1f} s")
    traj = slam.trajectory()
    return dict(traj=traj, process_s=process_s, wall_s=time.perf_counter() - t_start,
                ms_per_scan=process_s * 1e3 / n, loop_edges=slam.n_loop_edges, keyframes=slam.n_keyframes,
                grid=slam.grid())


def as_mapping(traj: np.ndarray) -> dict:
    return {float(row[0]): (float(row[1]), float(row[2]), float(row[3])) for row in traj}


# --- map picture ---------------------------------------------------------------------------------------
def map_image(grid, traj: np.ndarray, caption: str, margin: int = 10):
    """BGR image of ``grid``: free white, occupied black, unknown grey, the trajectory red; y up."""
    import cv2
    p, known = np.asarray(grid.probability, dtype=np.float32), np.asarray(grid.known, dtype=bool)
    img = np.full(p.shape, 128, dtype=np.uint8)
    img[known] = np.clip(np.rint(255.0 * (1.0 - p[known])), 0, 255).astype(np.uint8)
    img = cv2.cvtColor(img, cv2.COLOR_GRAY2BGR)
    cols = (traj[:, 1] - grid.origin_x) / grid.resolution
    rows = (traj[:, 2] - grid.origin_y) / grid.resolution
    # crop to the known area (and the trajectory), a few cells of margin
    kr, kc = np.nonzero(known)
    r_all = np.concatenate([kr, rows.astype(int)]) if len(kr) else rows.astype(int)
    c_all = np.concatenate([kc, cols.astype(int)]) if len(kc) else cols.astype(int)
    r0, r1 = max(int(r_all.min()) - margin, 0), min(int(r_all.max()) + margin + 1, p.shape[0])
    c0, c1 = max(int(c_all.min()) - margin, 0), min(int(c_all.max()) + margin + 1, p.shape[1])
    img = np.ascontiguousarray(img[r0:r1, c0:c1])
    pts = np.stack([cols - c0, rows - r0], axis=1)
    pts = np.rint(pts).astype(np.int32).reshape(-1, 1, 2)
    cv2.polylines(img, [pts], isClosed=False, color=(0, 0, 255), thickness=1, lineType=cv2.LINE_AA)
    img = np.ascontiguousarray(img[::-1])     # row 0 = lowest y: flip so y points up
    cv2.putText(img, caption, (5, 15), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (0, 0, 200), 1, cv2.LINE_AA)
    return img


def write_png(path: Path, img) -> None:
    import cv2
    ok, buf = cv2.imencode(".png", img)
    if not ok:
        raise RuntimeError(f"cv2 could not encode {path}")
    write_bytes_atomic(path, buf.tobytes())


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
        log = read_log(log_path, max_scans=args.max_scans)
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
                run = run_method(m, log, d)
                sc = score(as_mapping(run["traj"]), inside)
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
                r = runs[best]
                cap = f"{d} {best}: {res[d][best]['trans']:.4f} m over {len(inside)} relations"
                write_png(png, map_image(r["grid"], r["traj"], cap))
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
