"""Checks that hold only on a fast, otherwise idle host (latency upper bounds, throughput under load,
RSS bounds): `make perf` runs them, `make test` leaves them out. In pytest they carry the ``perf``
marker; a rostest check script asks :func:`enabled` (test_graph.py's perf pass sets OFFLOAD_NAV_PERF=1)
or decorates a test method with :data:`perf_only`."""
import os
import unittest

ENV = "OFFLOAD_NAV_PERF"


def enabled() -> bool:
    return os.environ.get(ENV) == "1"


perf_only = unittest.skipUnless(enabled(), f"holds only on a fast, otherwise idle host: make perf ({ENV}=1)")
