"""Every node refuses a bad start (a param out of range, a missing world or policy file) with one fatal
line naming the node and the param or file, and exits with 1: no traceback, no node left running."""
import subprocess
from pathlib import Path

import pytest

from support.private_master import needs_ros, private_master
from support.reliability_log import record

PKG = Path(__file__).resolve().parents[1]

# (script, private params, what the fatal line must name)
BAD_STARTS = [
    ("scan_clipper", ["_max_range:=-1.0"], "max_range"),
    ("map_fusion", ["_rate:=0.0"], "rate"),
    ("navigator", ["_no_such_param:=1"], "no_such_param"),
    ("grid_slam", ["_map_update_interval:=-5.0"], "map_update_interval"),
    ("jackal_sim", ["_world:=/nonexistent/world.yaml"], "/nonexistent/world.yaml"),
    ("cloud_link", ["_bandwidth:=-1.0"], "bandwidth"),
    ("offload_agent", ["_policy:=/nonexistent/policy.pt"], "/nonexistent/policy.pt"),
    # (the master keeps the last start's params: policy set back)
    ("offload_agent", ["_policy:=heuristic", "_corrections_log:=/proc/no_such_dir/corrections.jsonl"],
     "corrections_log"),
    ("operator_marker", ["_service_timeout:=-1.0"], "service_timeout"),
]


@pytest.fixture(scope="module")
def master():
    with private_master() as env:
        yield env


@needs_ros
@pytest.mark.reliability
@pytest.mark.parametrize("script,params,named", BAD_STARTS, ids=[b[0] for b in BAD_STARTS])
def test_a_bad_start_is_one_named_fatal_line_and_exit_1(master, tmp_path, script, params, named):
    env = dict(master, ROS_LOG_DIR=str(tmp_path))
    proc = subprocess.run([str(PKG / "scripts" / script), f"__name:={script}", *params], env=env,
                          capture_output=True, text=True, timeout=120)
    out = proc.stdout + proc.stderr
    record("bad_node_starts", inputs=1, crashes=int(proc.returncode not in (0, 1) or "Traceback" in out))
    assert proc.returncode == 1, out
    assert "Traceback" not in out, out
    fatal = [line for line in out.splitlines() if "[FATAL]" in line]
    assert len(fatal) == 1, out
    assert f"/{script}" in fatal[0] and named in fatal[0], fatal[0]


def test_a_timer_publishing_into_the_shutdown_ends_quietly_and_raises_otherwise(monkeypatch):
    rospy = pytest.importorskip("rospy")
    from offload_nav.ros.startup import shutdown_safe

    def publish(_event):
        raise rospy.ROSException("publish() to a closed topic")

    guarded = shutdown_safe(publish)
    monkeypatch.setattr(rospy, "is_shutdown", lambda: True)
    assert guarded(None) is None
    monkeypatch.setattr(rospy, "is_shutdown", lambda: False)
    with pytest.raises(rospy.ROSException, match="closed topic"):
        guarded(None)
    assert shutdown_safe(lambda event: event * 2)(21) == 42
