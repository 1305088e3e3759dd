"""CloudWatch: the cloud's availability from its connection and its answers (no ROS)."""
import pytest

from offload_nav.net.cloud_watch import CloudWatch


def watch() -> CloudWatch:
    return CloudWatch(map_interval=1.0, timeout=2.0, retry=5.0)


def test_not_connected_is_unavailable_and_names_the_server_and_topic():
    ok, why = watch().status(False, 0.0, "/cloud_slam", "/cloud/scan")
    assert not ok and why == "/cloud_slam does not subscribe to /cloud/scan"


def test_connected_without_scans_is_available():
    assert watch().status(True, 100.0) == (True, "")


def test_unanswered_scan_times_out_then_the_cloud_gets_another_chance():
    w = watch()
    w.scan_delivered(stamp=10.0, now=10.1)
    assert w.status(True, 12.1)[0]                 # exactly timeout: not yet
    ok, why = w.status(True, 12.2)
    assert not ok and "no map from the cloud for 2 s" in why
    assert not w.status(True, 17.1)[0]             # 4.9 s into the 5 s retry
    assert w.status(True, 17.2)[0]                 # another chance
    w.scan_delivered(stamp=17.0, now=17.3)         # and silent again: unavailable after the timeout
    assert w.status(True, 19.3)[0] and not w.status(True, 19.4)[0]


def test_a_map_answers_and_clears_an_unresponsive_cloud():
    w = watch()
    w.scan_delivered(10.0, 10.0)
    assert not w.status(True, 13.0)[0]
    w.map_received(stamp=12.5)
    assert w.status(True, 13.1) == (True, "")


def test_scans_within_the_map_interval_of_the_last_map_call_for_no_answer():
    w = watch()
    w.map_received(stamp=10.0)
    w.scan_delivered(stamp=10.9, now=11.0)         # the server maps every 1 s: no new map due for it
    assert w.status(True, 20.0)[0]
    w.scan_delivered(stamp=11.0, now=21.0)         # 1 s after the map: a map is due
    assert w.status(True, 23.0)[0] and not w.status(True, 23.1)[0]


def test_only_the_first_unanswered_scan_starts_the_clock():
    w = watch()
    w.scan_delivered(10.0, 10.0)
    w.scan_delivered(11.5, 11.5)                   # later scans do not push the deadline back
    assert not w.status(True, 12.1)[0]


def test_disconnecting_forgets_the_pending_answer():
    w = watch()
    w.scan_delivered(10.0, 10.0)
    assert not w.status(False, 11.0)[0]
    assert w.status(True, 13.0)[0]                 # reconnected (respawned): a fresh start


def test_reset_forgets_everything():
    w = watch()
    w.scan_delivered(10.0, 10.0)
    assert not w.status(True, 13.0)[0]
    w.reset()
    assert w.status(True, 13.1)[0] and w.map_stamp is None


@pytest.mark.parametrize("args", [(-1.0, 2.0, 5.0), (1.0, 0.0, 5.0), (1.0, 2.0, float("nan"))])
def test_bad_periods_are_refused(args):
    with pytest.raises(ValueError, match="CloudWatch"):
        CloudWatch(*args)
