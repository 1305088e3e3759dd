"""The robot <-> cloud link: eq. 2.4 capacity, latency and queueing, loss, world overrides, counters."""
import math

import numpy as np
import pytest

from offload_nav.core.params import ConfigError, from_mapping
from offload_nav.net.delay_line import DelayLine
from offload_nav.net.link_model import (LinkConfig, LinkModel, Throttle, capacity_bps, effective_channel,
                                        loss_probability)
from offload_nav.world.model import NetworkSpec

AP = NetworkSpec(access_point=(0.0, 0.0), range=18.0)
SCAN_BYTES = 2937      # a 720-beam LaserScan with frame_id "laser", serialized
MAP_BYTES = 112099     # a 400 x 280 OccupancyGrid with frame_id "map", serialized


def model(network=AP, **overrides):
    return LinkModel(LinkConfig(**overrides), network, np.random.default_rng(1))


def eq_2_4(d, B=1.0e6, P=0.1, alpha=3.5, N=1.0, sigma2=1.0e-7):
    return B * math.log2(1.0 + P * d ** -alpha / (N * sigma2))


# --- capacity ------------------------------------------------------------------------------------

def test_capacity_matches_eq_2_4_by_hand():
    # d = 10: 10^-3.5 = 3.16228e-4; P d^-a / (N s^2) = 0.1 * 3.16228e-4 / 1e-7 = 316.228; log2(317.228) = 8.30937
    assert capacity_bps(10.0, 1.0e6, 0.1, 3.5, 1.0, 1.0e-7) == pytest.approx(8.30937e6, rel=1e-5)
    # d = 2, alpha 2, N 4: 0.5 * 2^-2 / (4 * 1e-3) = 31.25; log2(32.25) = 5.01123; times B = 2e6
    assert capacity_bps(2.0, 2.0e6, 0.5, 2.0, 4.0, 1.0e-3) == pytest.approx(2.0e6 * 5.01123, rel=1e-5)


def test_default_figures_quoted_in_the_docstring():
    m = model()
    for d, mbit in ((1.0, 19.93), (5.0, 11.81), (10.0, 8.31), (18.0, 5.37)):
        assert m.state_at(d, 0.0).capacity_bps / 1e6 == pytest.approx(mbit, abs=0.01)
    assert 8 * SCAN_BYTES / m.state_at(18.0, 0.0).capacity_bps + 0.02 == pytest.approx(0.0244, abs=1e-4)
    assert 8 * MAP_BYTES / m.state_at(18.0, 0.0).capacity_bps + 0.02 == pytest.approx(0.1869, abs=1e-4)


def test_capacity_decreases_with_distance_and_is_zero_beyond_range():
    m = model()
    caps = [m.state_at(d, 0.0).capacity_bps for d in np.linspace(0.5, 18.0, 50)]
    assert all(a > b for a, b in zip(caps, caps[1:]))
    s = m.state_at(0.0, 18.01)
    assert not s.up and s.capacity_bps == 0.0 and s.loss_probability == 1.0
    assert s.distance == pytest.approx(18.01) and s.distance_to_edge == pytest.approx(-0.01)
    edge = m.state_at(18.0, 0.0)
    assert edge.up and edge.capacity_bps == pytest.approx(eq_2_4(18.0))


def test_min_distance_clamps_capacity():
    m = model()
    at_clamp = eq_2_4(0.5)
    assert m.state_at(0.0, 0.0).capacity_bps == pytest.approx(at_clamp)
    assert m.state_at(0.2, 0.0).capacity_bps == pytest.approx(at_clamp)
    assert m.state_at(0.6, 0.0).capacity_bps < at_clamp
    assert math.isfinite(capacity_bps(0.0, 1e6, 0.1, 3.5, 1.0, 1e-7))
    assert model(min_distance=2.0).state_at(1.0, 0.0).capacity_bps == pytest.approx(eq_2_4(2.0))


# --- latency and queueing ------------------------------------------------------------------------

def test_single_message_latency_is_transmission_plus_base_rtt():
    m = model()
    cap = eq_2_4(5.0)
    arrival = m.send(SCAN_BYTES, 100.0, 3.0, 4.0)
    assert arrival - 100.0 == pytest.approx(8 * SCAN_BYTES / cap + 0.02, rel=1e-12)
    assert m.last_latency == pytest.approx(arrival - 100.0)
    # an idle transmitter later: no queueing left
    arrival2 = m.send(SCAN_BYTES, 200.0, 3.0, 4.0)
    assert arrival2 - 200.0 == pytest.approx(8 * SCAN_BYTES / cap + 0.02, rel=1e-12)


def test_burst_queues_behind_the_first_message_and_arrives_in_order():
    m = model(loss_edge=0.0)
    cap = eq_2_4(10.0)
    tx_map, tx_scan = 8 * MAP_BYTES / cap, 8 * SCAN_BYTES / cap
    a1 = m.send(MAP_BYTES, 0.0, 10.0, 0.0)
    a2 = m.send(SCAN_BYTES, 0.001, 10.0, 0.0)
    assert a1 == pytest.approx(tx_map + 0.02)
    assert a2 - 0.001 == pytest.approx((tx_map - 0.001) + tx_scan + 0.02)   # waits for the map's air time
    arrivals = [m.send(int(s), 1.0 + 0.001 * i, 10.0, 0.0) for i, s in enumerate(np.linspace(100, 50000, 40))]
    assert all(a is not None for a in arrivals)
    assert arrivals == sorted(arrivals)


def test_directions_have_separate_transmitters():
    m = model()
    m.send(MAP_BYTES, 0.0, 10.0, 0.0, direction="down")
    up = m.send(SCAN_BYTES, 0.0, 10.0, 0.0, direction="up")
    assert up == pytest.approx(8 * SCAN_BYTES / eq_2_4(10.0) + 0.02)
    with pytest.raises(ValueError):
        m.send(10, 0.0, 0.0, 0.0, direction="sideways")


def test_queue_overflow_drops():
    m = model(max_queue_delay=0.5, loss_edge=0.0)
    cap = eq_2_4(10.0)
    per_map = 8 * MAP_BYTES / cap                     # ~0.108 s on the air
    results = [m.send(MAP_BYTES, 0.0, 10.0, 0.0) for _ in range(10)]
    kept = int(0.5 // per_map) + 1                    # the first one waits 0, the k-th (k-1) * per_map
    assert all(r is not None for r in results[:kept])
    assert all(r is None for r in results[kept:])
    assert m.drops["queue"] == 10 - kept and m.messages_dropped == 10 - kept
    # once the transmitter has caught up, messages go through again
    assert m.send(SCAN_BYTES, 10.0, 10.0, 0.0) is not None


# --- loss ----------------------------------------------------------------------------------------

def test_loss_probability_grows_to_the_edge():
    m = model()
    ps = [m.state_at(d, 0.0).loss_probability for d in np.linspace(0.0, 18.0, 30)]
    assert ps[0] == 0.0 and ps[-1] == pytest.approx(0.3)
    assert all(a < b for a, b in zip(ps, ps[1:]))
    assert loss_probability(9.0, 18.0, 0.1, 0.5, 2.0) == pytest.approx(0.1 + 0.4 * 0.25)


@pytest.mark.parametrize("d", [12.0, 16.2, 17.5])
def test_empirical_drop_rate_matches_p_of_d(d):
    m = model()
    p = m.state_at(d, 0.0).loss_probability
    n = 5000
    dropped = sum(m.send(SCAN_BYTES, 0.1 * i, d, 0.0) is None for i in range(n))
    assert dropped / n == pytest.approx(p, abs=0.025)
    assert m.drops["loss"] == dropped and m.drops["queue"] == 0


def test_no_drops_at_the_access_point_with_defaults():
    m = model()
    assert all(m.send(SCAN_BYTES, 0.1 * i, 0.0, 0.0) is not None for i in range(2000))
    assert m.messages_dropped == 0


def test_everything_dropped_beyond_range():
    m = model()
    assert all(m.send(SCAN_BYTES, 0.1 * i, 0.0, 18.5) is None for i in range(200))
    assert m.drops["down"] == 200 and m.bytes_carried == {"up": 0, "down": 0}
    assert m.last_latency is None


def test_lost_messages_still_take_air_time():
    m = model(loss_base=1.0, loss_edge=1.0)
    assert m.send(MAP_BYTES, 0.0, 10.0, 0.0) is None
    assert m.queue_delay(0.0) == pytest.approx(8 * MAP_BYTES / eq_2_4(10.0))


def test_seeded_loss_is_reproducible():
    runs = []
    for _ in range(2):
        m = LinkModel(LinkConfig(seed=7), AP)
        runs.append([m.send(SCAN_BYTES, 0.1 * i, 17.0, 0.0) is None for i in range(300)])
    assert runs[0] == runs[1] and any(runs[0]) and not all(runs[0])


# --- fault injection -----------------------------------------------------------------------------

def test_extra_loss_combines_independently_with_p_of_d():
    m = model(extra_loss=0.3)
    assert m.state_at(0.0, 0.0).loss_probability == pytest.approx(0.3)
    p = model().state_at(16.0, 0.0).loss_probability
    assert m.state_at(16.0, 0.0).loss_probability == pytest.approx(1.0 - (1.0 - p) * 0.7)
    n = 5000
    dropped = sum(m.send(SCAN_BYTES, 0.1 * i, 0.0, 0.0) is None for i in range(n))
    assert dropped / n == pytest.approx(0.3, abs=0.025)
    assert m.drops["loss"] == dropped


def test_set_faults_at_run_time_forces_the_link_down_and_back():
    m = model()
    assert m.send(SCAN_BYTES, 0.0, 1.0, 0.0) is not None
    m.set_faults(force_down=True)
    state = m.state_at(1.0, 0.0)
    assert not state.up and state.capacity_bps == 0.0 and state.loss_probability == 1.0
    assert state.distance_to_edge == pytest.approx(17.0), "the geometry is unchanged"
    assert all(m.send(SCAN_BYTES, 0.1 * i, 1.0, 0.0) is None for i in range(1, 20))
    assert m.drops["down"] == 19
    m.set_faults(extra_loss=1.0)
    m.set_faults(force_down=False)      # None keeps the other fault
    assert m.forced_down is False and m.extra_loss == 1.0
    assert m.send(SCAN_BYTES, 5.0, 1.0, 0.0) is None and m.drops["loss"] == 1
    m.set_faults(extra_loss=0.0)
    assert m.send(SCAN_BYTES, 6.0, 1.0, 0.0) is not None
    assert model(force_down=True).state_at(0.0, 0.0).up is False
    for bad in (-0.1, 1.5, math.nan, "0.3"):
        with pytest.raises(ValueError, match="extra_loss"):
            m.set_faults(extra_loss=bad)


# --- world overrides, counters, reset --------------------------------------------------------------

def test_world_network_spec_overrides_channel_parameters():
    world_ap = NetworkSpec(access_point=(1.0, 1.0), range=20.0, bandwidth=20.0e6, path_loss_exponent=3.0,
                           noise_power=1.0e-10)
    m = model(world_ap)
    assert m.channel.bandwidth == 20.0e6 and m.channel.path_loss_exponent == 3.0
    assert m.channel.tx_power == 0.1 and m.channel.interferers == 1.0     # not given: the config's
    assert m.state_at(11.0, 1.0).capacity_bps == pytest.approx(eq_2_4(10.0, B=20e6, alpha=3.0, sigma2=1e-10))
    only_b = model(NetworkSpec(access_point=(0.0, 0.0), range=18.0, bandwidth=2.0e6))
    assert only_b.state_at(5.0, 0.0).capacity_bps == pytest.approx(2 * model().state_at(5.0, 0.0).capacity_bps)
    assert model(world_ap).state_at(0.0, 20.5).up        # the world's range and access point count


def test_world_with_zero_interferers_is_rejected():
    with pytest.raises(ConfigError, match="interferers"):
        effective_channel(LinkConfig(), NetworkSpec((0.0, 0.0), 10.0, interferers=0.0), "w.yaml")


def test_byte_counters_count_carried_messages_only():
    m = model()
    m.send(SCAN_BYTES, 0.0, 1.0, 0.0, "up")
    m.send(SCAN_BYTES, 0.1, 1.0, 0.0, "up")
    m.send(MAP_BYTES, 0.0, 1.0, 0.0, "down")
    m.send(MAP_BYTES, 1.0, 30.0, 0.0, "down")           # down: not carried
    assert m.bytes_carried == {"up": 2 * SCAN_BYTES, "down": MAP_BYTES}
    assert m.messages_dropped == 1
    lossy = model(loss_base=1.0, loss_edge=1.0)
    lossy.send(SCAN_BYTES, 0.0, 1.0, 0.0)
    assert lossy.bytes_carried["up"] == 0 and lossy.drops["loss"] == 1
    m.reset()
    assert m.bytes_carried == {"up": 0, "down": 0} and m.messages_dropped == 0 and m.last_latency is None
    assert m.send(SCAN_BYTES, 0.0, 1.0, 0.0) == pytest.approx(8 * SCAN_BYTES / eq_2_4(1.0) + 0.02)


# --- DelayLine and Throttle ------------------------------------------------------------------------

def test_delay_line_pops_due_items_in_arrival_order():
    line = DelayLine()
    for t, item in ((0.3, "c"), (0.1, "a"), (0.2, "b"), (0.2, "b2"), (0.5, "e")):
        line.push(t, item)
    assert line.pop_due(0.05) == []
    assert line.pop_due(0.2) == ["a", "b", "b2"]       # due at exactly its arrival; ties in push order
    assert len(line) == 2 and line.next_arrival() == 0.3
    assert line.pop_due(1.0) == ["c", "e"]
    assert line.pop_due(2.0) == [] and line.next_arrival() is None
    with pytest.raises(ValueError):
        line.push(math.nan, "x")


def test_throttle():
    t = Throttle(5.0)
    assert [t.allow(0.1 * i) for i in range(6)] == [True, False, True, False, True, False]
    assert all(Throttle(0.0).allow(0.0) for _ in range(3))


# --- configuration -------------------------------------------------------------------------------

@pytest.mark.parametrize("key, value", [("bandwidth", 0.0), ("loss_edge", 1.5), ("force", "maybe"),
                                        ("noise_power", -1e-9), ("state_rate", 0.0), ("seed", -2),
                                        ("base_rtt", math.inf), ("interferers", 0.0),
                                        ("extra_loss", 1.2), ("force_down", "yes"), ("cloud_timeout", 0.0)])
def test_config_errors_name_the_parameter(key, value):
    with pytest.raises(ConfigError, match=f"'{key}'"):
        from_mapping(LinkConfig, {key: value}, "cloud_link ~params")


def test_config_rejects_unknown_keys_and_inconsistent_loss():
    with pytest.raises(ConfigError, match="bandwith"):
        from_mapping(LinkConfig, {"bandwith": 1e6}, "cloud_link ~params")
    with pytest.raises(ConfigError, match="loss_edge"):
        LinkModel(LinkConfig(loss_base=0.5, loss_edge=0.2), AP)
    with pytest.raises(ConfigError, match="bandwidth"):
        LinkModel(LinkConfig(bandwidth=-1.0), AP)
