"""Motions and paths: linear discretization against q0 + s (q1 - q0), splines against the
straight flange line of the independent URDF FK, errors as the C++ API raises them."""
import numpy as np
import pytest

import swept
from conftest import random_q


def test_linear_discretize_is_the_joint_space_line(kr6):
    rng = np.random.default_rng(3)
    q0, q1 = random_q(kr6, rng), random_q(kr6, rng)
    path = swept.Path(kr6, swept.LinearMotion(q0, q1))
    assert path.type == "linear" and path.dof == 6 and path.steps == 200
    for n in (1, 7, 200):
        qs = path.discretize(n)
        assert qs.shape == (n + 1, 6) and qs.dtype == np.float64
        s = np.arange(n + 1)[:, None] / n
        np.testing.assert_allclose(qs, q0 + s * (q1 - q0), atol=1e-12)
    np.testing.assert_allclose(path.at(0.25), q0 + 0.25 * (q1 - q0), atol=1e-12)


def test_knots_are_a_read_only_view(kr6):
    rng = np.random.default_rng(4)
    path = swept.Path(kr6, swept.LinearMotion(random_q(kr6, rng), random_q(kr6, rng)))
    k = path.knots
    assert k.shape == (201, 6) and not k.flags.writeable and not k.flags.owndata
    np.testing.assert_array_equal(k, path.discretize(200))
    assert path.knot_s.shape == (201,)
    with pytest.raises(ValueError):
        k[0, 0] = 1.0


def test_spline_moves_the_flange_on_a_straight_line(kr6, kr6_urdf):
    # A short move of the wrist joints away from singularities: feasible for the IK.
    q0 = np.array([0.3, -1.2, 1.4, 0.2, 0.6, 0.1])
    q1 = q0 + np.array([0.25, 0.15, -0.2, 0.1, -0.15, 0.2])
    path = swept.Path(kr6, swept.SplineMotion(q0, q1))
    assert path.type == "spline"
    knots = path.knots
    np.testing.assert_allclose(knots[0], q0, atol=1e-9)
    np.testing.assert_allclose(knots[-1], q1, atol=1e-6)
    p0, p1 = kr6_urdf.fk(q0)["flange"][:3, 3], kr6_urdf.fk(q1)["flange"][:3, 3]
    direction = (p1 - p0) / np.linalg.norm(p1 - p0)
    for q in knots:
        p = kr6_urdf.fk(q)["flange"][:3, 3]
        off_line = (p - p0) - np.dot(p - p0, direction) * direction
        assert np.linalg.norm(off_line) < 1e-6


def test_infeasible_spline_raises_infeasible_motion(kr6):
    # Through the stretched arm's singularity and beyond its reach: the flange line between these
    # two configurations leaves the workspace.
    q0 = np.array([0.0, -0.2, 0.2, 0.0, 0.5, 0.0])
    q1 = np.array([2.8, -0.2, 0.2, 0.0, 0.5, 0.0])
    with pytest.raises(swept.InfeasibleMotion) as e:
        swept.Path(kr6, swept.SplineMotion(q0, q1))
    assert isinstance(e.value, RuntimeError)
    assert e.value.reason and 0 <= e.value.s <= 1
    assert "infeasible motion" in str(e.value)


def test_composite_chains_its_segments(kr6):
    rng = np.random.default_rng(5)
    a, b, c = random_q(kr6, rng), random_q(kr6, rng), random_q(kr6, rng)
    m = swept.CompositeMotion([swept.LinearMotion(a, b), swept.LinearMotion(b, c)])
    assert m.type == "composite" and len(m.segments) == 2
    np.testing.assert_array_equal(m.q0, a)
    np.testing.assert_array_equal(m.q1, c)
    path = swept.Path(kr6, m)
    assert path.steps == 400
    np.testing.assert_allclose(path.at(0.0), a, atol=1e-12)
    np.testing.assert_allclose(path.at(1.0), c, atol=1e-12)
    broken = swept.CompositeMotion([swept.LinearMotion(a, b), swept.LinearMotion(c, a)])
    with pytest.raises(ValueError, match="segment"):
        swept.Path(kr6, broken)


def test_bad_motions_are_value_errors_with_the_cpp_message(kr6):
    with pytest.raises(ValueError, match="joint_a1"):
        swept.Path(kr6, swept.LinearMotion([9, 0, 0, 0, 0, 0], np.zeros(6)))
    with pytest.raises(ValueError, match="6"):
        swept.Path(kr6, swept.LinearMotion([0, 0, 0], [0, 0, 0]))
    with pytest.raises(TypeError):
        swept.LinearMotion("q0", np.zeros(6))
    with pytest.raises(ValueError, match="at least 1"):
        swept.Path(kr6, swept.LinearMotion(np.zeros(6), np.zeros(6))).discretize(0)
