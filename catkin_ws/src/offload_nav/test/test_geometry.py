"""The package's one copy of pose and quaternion maths (offload_nav.core.geometry)."""
import math

import numpy as np
import pytest

from offload_nav.core import geometry as g


def test_compose_and_inverse_are_se2():
    a, b = (1.0, 2.0, 0.5), (-0.3, 0.7, 2.9)
    ab = g.compose(a, b)
    ca, sa = math.cos(0.5), math.sin(0.5)
    assert ab[:2] == pytest.approx((1.0 + ca * -0.3 - sa * 0.7, 2.0 + sa * -0.3 + ca * 0.7))
    assert ab[2] == pytest.approx(g.wrap_angle(3.4))
    assert g.compose(a, g.inverse(a)) == pytest.approx((0.0, 0.0, 0.0), abs=1e-12)
    assert g.compose(g.inverse(a), ab) == pytest.approx(b)


def test_wrap_angle_range():
    for a in np.linspace(-20, 20, 81):
        w = g.wrap_angle(a)
        assert -math.pi <= w <= math.pi and math.cos(w) == pytest.approx(math.cos(a))


def test_yaw_quaternion_round_trips_and_planar_check():
    for yaw in (-3.0, -0.4, 0.0, 1.2, 3.1):
        q = g.yaw_to_quat(yaw)
        assert g.quat_to_yaw(*q) == pytest.approx(yaw) and g.planar_yaw(q) == pytest.approx(yaw)
    assert g.planar_yaw(g.rpy_to_quat(0.2, 0.0, 1.0)) is None


def test_rpy_matrix_and_rotation_agree():
    q = g.rpy_to_quat(0.3, -0.2, 1.1)
    m = np.array(g.quat_to_matrix(q))
    cr, sr, cp, sp, cy, sy = (math.cos(0.3), math.sin(0.3), math.cos(-0.2), math.sin(-0.2), math.cos(1.1),
                              math.sin(1.1))
    ref = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]]) @ np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]]) \
        @ np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    assert m == pytest.approx(ref)
    v = (0.4, -1.0, 2.0)
    assert g.quat_rotate(q, v) == pytest.approx(tuple(ref @ np.array(v)))
    q2 = g.rpy_to_quat(0.0, 0.5, 0.0)
    assert np.array(g.quat_to_matrix(g.quat_mul(q, q2))) == pytest.approx(m @ np.array(g.quat_to_matrix(q2)))


def test_compose_3d_matches_matrices():
    parent = ((1.0, 2.0, 3.0), g.rpy_to_quat(0.1, 0.2, 0.3))
    child = ((0.5, -0.5, 1.0), g.rpy_to_quat(-0.3, 0.0, 1.0))
    (p, q) = g.compose_3d(parent, child)
    r = np.array(g.quat_to_matrix(parent[1]))
    assert p == pytest.approx(tuple(np.array(parent[0]) + r @ np.array(child[0])))
    assert np.array(g.quat_to_matrix(q)) == pytest.approx(r @ np.array(g.quat_to_matrix(child[1])))
    assert sum(c * c for c in q) == pytest.approx(1.0)
