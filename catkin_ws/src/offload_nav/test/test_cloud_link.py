"""The link's behaviour shared by the training env and the cloud_link node (offload_nav.net.cloud_link)."""
import math

import numpy as np
import pytest

from offload_nav.net.cloud_link import CloudLink, episode_link_rng
from offload_nav.net.link_model import LinkConfig
from offload_nav.slam.grid_slam import MapSchedule
from offload_nav.world.model import NetworkSpec

AP = NetworkSpec(access_point=(0.0, 0.0), range=18.0)
SCAN, MAP = 2937, 112099   # bytes


def link(**overrides):
    # lossless unless asked: the rules, not the channel, are under test
    cfg = dict(loss_edge=0.0, **overrides)
    return CloudLink(LinkConfig(**cfg), AP, rng=np.random.default_rng(0))


def test_scans_go_up_only_while_offloading_and_arrive_after_their_latency():
    lk = link()
    assert lk.send_scan("s0", SCAN, 0.0, 0.0, 1.0, 0.0) is None      # not offloading
    assert lk.set_offloading(True, 0.1, 1.0, 0.0) and not lk.set_offloading(True, 0.1, 1.0, 0.0)
    arrival = lk.send_scan("s1", SCAN, 0.1, 0.1, 1.0, 0.0)
    latency = 8 * SCAN / lk.state_at(1.0, 0.0).capacity_bps + lk.config.base_rtt
    assert arrival == pytest.approx(0.1 + latency)
    assert lk.deliver(arrival - 1e-6) == ([], [])
    scans, maps = lk.deliver(arrival)
    assert [m.item for m in scans] == ["s1"] and scans[0].stamp == 0.1 and maps == []


def test_max_scan_rate_throttles_the_scans_sent_up():
    lk = link(max_scan_rate=2.0)
    lk.set_offloading(True, 0.0, 1.0, 0.0)
    sent = [lk.send_scan(i, SCAN, t, t, 1.0, 0.0) is not None for i, t in enumerate(np.arange(0.0, 1.0, 0.1))]
    assert sent == [True, False, False, False, False, True, False, False, False, False]


def test_maps_go_down_while_offloading_and_the_answering_map_after_it_stopped():
    lk = link()
    lk.set_offloading(True, 0.0, 1.0, 0.0)
    lk.send_scan("s", SCAN, 1.0, 1.0, 1.0, 0.0)
    (scan,), _ = lk.deliver(2.0)
    assert lk.map_from_cloud("m1", MAP, 1.0, 2.0, 1.0, 0.0) is not None       # offloading: forwarded
    lk.send_scan("s2", SCAN, 2.5, 2.5, 1.0, 0.0)
    lk.set_offloading(False, 2.6, 1.0, 0.0)
    _, early = lk.deliver(3.0)                                                 # s2 reaches the cloud
    assert lk.map_from_cloud("old", MAP, 2.0, 3.1, 1.0, 0.0) is None           # older than s2: not its answer
    assert lk.map_from_cloud("answer", MAP, 2.5, 3.2, 1.0, 0.0) is not None    # answers s2: still goes down
    assert lk.map_from_cloud("later", MAP, 3.5, 4.0, 1.0, 0.0) is None         # answered already
    _, maps = lk.deliver(10.0)
    assert [m.item for m in early + maps] == ["m1", "answer"]


def test_starting_to_offload_sends_the_newest_map_again():
    lk = link()
    assert lk.map_from_cloud("m", MAP, 1.0, 1.0, 1.0, 0.0) is None      # not offloading: kept, not sent
    lk.set_offloading(True, 2.0, 1.0, 0.0)
    _, maps = lk.deliver(3.0)
    assert [m.item for m in maps] == ["m"] and lk.model.bytes_carried["down"] == MAP


def test_a_scan_that_calls_for_a_map_and_gets_none_makes_the_cloud_unavailable():
    lk = link(cloud_map_interval=1.0, cloud_timeout=2.0, cloud_retry=5.0)
    lk.set_offloading(True, 0.0, 1.0, 0.0)
    lk.send_scan("s", SCAN, 0.0, 0.0, 1.0, 0.0)
    lk.deliver(0.5)
    assert lk.cloud_status(True, 2.0)[0]
    available, why = lk.cloud_status(True, 2.6)
    assert not available and "no map from the cloud" in why
    assert not lk.cloud_status(False, 3.0)[0]


def test_reset_drops_what_is_in_flight_and_forgets_the_map():
    lk = link()
    lk.set_offloading(True, 0.0, 1.0, 0.0)
    lk.send_scan("s", SCAN, 0.0, 0.0, 1.0, 0.0)
    lk.map_from_cloud("m", MAP, 0.0, 0.0, 1.0, 0.0)
    lk.reset(forget_map=False)
    assert lk.deliver(100.0) == ([], []) and lk.latest_map.item == "m" and lk.model.bytes_carried["up"] == 0
    lk.reset()
    assert lk.latest_map is None and lk.offloading     # a reset empties the link, it decides nothing


def test_a_seeded_reset_loses_what_a_fresh_episodes_link_loses():
    """The ROS graph's cloud_link, reset with an episode seed, drops the scans the training env's link of
    that episode (built fresh with episode_link_rng) drops."""
    def losses(lk):
        lk.set_offloading(True, 0.0, 1.0, 0.0)
        return [lk.send_scan(i, SCAN, 0.1 * i, 0.1 * i, 1.0, 0.0) is None for i in range(40)]

    fresh = losses(CloudLink(LinkConfig(loss_edge=0.0, extra_loss=0.5), AP, rng=episode_link_rng(11)))
    used = link(extra_loss=0.5)
    losses(used)                               # a previous episode's draws
    used.reset(rng=episode_link_rng(11))
    assert losses(used) == fresh and 5 < sum(fresh) < 35
    used.reset()                               # unseeded: the generator runs on
    assert losses(used) != fresh


def test_a_link_down_drops_the_scan():
    lk = link()
    lk.set_offloading(True, 0.0, 30.0, 0.0)
    assert lk.send_scan("s", SCAN, 0.0, 0.0, 30.0, 0.0) is None and lk.model.drops["down"] == 1
    assert lk.next_arrival() is None


def test_map_schedule_is_grid_slams_rule():
    s = MapSchedule(1.0)
    stamps = [0.0, 0.1, 0.9, 1.0, 1.5, 2.05, 2.1]
    assert [s.due(t) for t in stamps] == [True, False, False, True, False, True, False]
    s.reset()
    assert s.due(2.2)
    with pytest.raises(ValueError):
        MapSchedule(-1.0)
    assert MapSchedule(0.0).due(0.0) and math.isfinite(s.last_stamp)
