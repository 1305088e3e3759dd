"""Shared by the benches: import path, one-core pinning, and writing figures."""
import os
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PKG = ROOT / "catkin_ws" / "src" / "offload_nav"
RESULTS = ROOT / "bench" / "results"

try:
    import offload_nav  # noqa: F401  (devel space when the workspace is sourced)
except ImportError:
    sys.path.insert(0, str(PKG / "src"))

from offload_nav.core.file_io import write_text_atomic  # noqa: E402

sys.path.insert(0, str(PKG / "test"))   # test/support: the test helpers the benches share (proc_memory)


ALL_CORES = frozenset(os.sched_getaffinity(0))


def unpin() -> None:
    """Back to every core (e.g. in a child process that must not inherit the pinning)."""
    os.sched_setaffinity(0, ALL_CORES)


def pin_to_one_core() -> int:
    """Runs this process on a single core, as the targets say; returns the core ($OFFLOAD_NAV_BENCH_CORE,
    else the first: two benches at once each take a core of their own)."""
    core = int(os.environ.get("OFFLOAD_NAV_BENCH_CORE", sorted(ALL_CORES)[0]))
    if core not in ALL_CORES:
        raise SystemExit(f"OFFLOAD_NAV_BENCH_CORE={core}: not one of this process's cores {sorted(ALL_CORES)}")
    os.sched_setaffinity(0, {core})
    return core


def host_reference_ms(repeats: int = 5) -> float:
    """Milliseconds of a fixed workload that none of our code is in: a Python loop (the env's glue runs
    in the interpreter) and small and large numpy array operations, the best of ``repeats``. A shared host's
    CPU speed can swing about 2x within an hour, so a bench figure is comparable to another only beside
    this one."""
    import numpy as np
    rng = np.random.default_rng(0)
    small, large = rng.random(720), rng.random(200_000)
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        acc = 0.0
        for i in range(60_000):
            acc += (i * 0.5) % 7.0
        for _ in range(2_000):
            acc += float(np.minimum(small, 0.5).sum())
        acc += float(np.sort(large)[100])
        best = min(best, time.perf_counter() - t0)
    return best * 1e3


def report(name: str, figures: dict, notes: list[str] | None = None) -> None:
    """Prints one `key: value` line per figure (last) and writes them to bench/results/<name>.txt."""
    RESULTS.mkdir(parents=True, exist_ok=True)
    lines = [f"# {n}" for n in notes or []] + [f"{k}: {v}" for k, v in figures.items()]
    write_text_atomic(RESULTS / f"{name}.txt", "\n".join(lines) + "\n")
    print("\n".join(lines))
