"""Ray for the CLIs that run beyond one process (``evaluate --workers N``, ``sweep``).

Imported only when more than one process is asked for: ``evaluate --workers 1`` never imports ray.
With no address (``--address`` or ``RAY_ADDRESS``) Ray starts embedded in this process with ``workers``
CPUs and no dashboard, and stops with it; with one, this process joins that cluster (started with
``ray start --head``) and leaves it running.
"""
from __future__ import annotations

import logging
import os
import socket
import sys
from pathlib import Path
from typing import Optional

REQUIREMENT = "ray==2.61.0"
# the object store holds only episode rows and policy files: no need for Ray's default 30 % of RAM
OBJECT_STORE_BYTES = 200 * 1024 * 1024


class RayError(Exception):
    """Ray is missing or the cluster cannot be reached: the CLIs print it and exit 2."""


def cluster_address(flag: Optional[str]) -> Optional[str]:
    """--address, else $RAY_ADDRESS, else None (a local, embedded Ray)."""
    return flag or os.environ.get("RAY_ADDRESS") or None


def _probe(address: str, timeout: float = 5.0) -> None:
    """A TCP connect to HOST:PORT first: ray.init on a dead address retries for a minute before failing."""
    if address == "auto" or "://" in address:
        return
    host, sep, port = address.rpartition(":")
    if not sep or not port.isdigit():
        raise RayError(f"Ray cluster address {address!r} is not HOST:PORT (e.g. 10.0.0.5:6379)")
    try:
        socket.create_connection((host, int(port)), timeout=timeout).close()
    except OSError as exc:
        raise RayError(f"cannot reach the Ray cluster at {address} ({exc}); start it there with "
                       f"`ray start --head --port {port}` or fix --address / RAY_ADDRESS") from None


def _package_on_worker_path() -> None:
    """Workers of an embedded Ray inherit this environment: make sure they import this offload_nav
    (the tests put src/ on sys.path, not on PYTHONPATH)."""
    import offload_nav
    root = str(Path(offload_nav.__file__).resolve().parents[1])
    paths = [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p]
    if root not in paths:
        os.environ["PYTHONPATH"] = os.pathsep.join([root] + paths)


def start(workers: int, address: Optional[str]):
    """(the ray module, whether this call started Ray and so must shut it down)."""
    try:
        import ray
    except ImportError:
        raise RayError(f"ray is not installed: pip install {REQUIREMENT} (it is in requirements.txt; "
                       "`make setup` installs it)") from None
    if ray.is_initialized():     # a caller (a test, a notebook) connected already
        return ray, False
    quiet = dict(include_dashboard=False, logging_level=logging.ERROR, log_to_driver=False)
    if address:
        _probe(address)
        try:
            ray.init(address=address, **quiet)
        except Exception as exc:   # ray raises ConnectionError, RuntimeError, ... depending on the failure
            raise RayError(f"cannot connect to the Ray cluster at {address}: {exc}") from None
    else:
        _package_on_worker_path()
        # "local": a Ray of our own; with no address ray.init would join any Ray running on this machine
        ray.init(address="local", num_cpus=workers, object_store_memory=OBJECT_STORE_BYTES, **quiet)
    return ray, True


def pin_threads() -> None:
    """One torch thread per worker: N workers then use N cores instead of fighting over them."""
    import torch
    torch.set_num_threads(1)


def fail(prog: str, exc: RayError) -> int:
    print(f"{prog}: {exc}", file=sys.stderr)
    return 2
