"""swept_sdf against a brute-force NumPy swept distance (primitives posed by the independent URDF
FK at 2,001 samples of s), and the array rules."""
import threading
import time

import numpy as np
import pytest

import reference
import swept
from conftest import random_q


def points_near_the_sweep(urdf, q0, q1, rng, n):
    """Points within about 15 cm of the swept volume: link origins at random s, jittered."""
    links = [l for l, _, _, _ in urdf.collision]
    pts = []
    for _ in range(n):
        s = rng.uniform()
        X = urdf.fk(q0 + s * (q1 - q0))[links[rng.integers(len(links))]]
        pts.append(X[:3, 3] + rng.normal(scale=0.08, size=3))
    return np.array(pts)


def test_swept_sdf_matches_brute_force(kr6, kr6_urdf):
    rng = np.random.default_rng(6)
    q0, q1 = random_q(kr6, rng), random_q(kr6, rng)
    q1 = q0 + 0.4 * (q1 - q0)  # a moderate motion, so that 2,001 samples are dense enough
    pts = points_near_the_sweep(kr6_urdf, q0, q1, rng, 40)
    d = swept.swept_sdf(kr6, swept.LinearMotion(q0, q1), pts)
    assert d.shape == (40,) and d.dtype == np.float64
    brute = reference.brute_swept_sdf(kr6_urdf, q0, q1, pts)
    # SweptSdf: f <= d <= f + 0.5 mm. Brute force: f <= brute <= f + (sampling gap), well under
    # 0.5 mm for this motion. Inside, both are minus the deepest single-element depth.
    np.testing.assert_allclose(d, brute, atol=1e-3)
    assert (d < 0).any() and (d > 0).any(), "the points should straddle the surface"


def test_float32_and_float64_points_agree_and_the_class_matches(kr6):
    rng = np.random.default_rng(7)
    motion = swept.LinearMotion(random_q(kr6, rng), random_q(kr6, rng))
    pts = rng.uniform([-1, -1, 0], [1, 1, 1.2], size=(30, 3)).astype(np.float32)
    d32 = swept.swept_sdf(kr6, motion, pts)
    d64 = swept.swept_sdf(kr6, motion, pts.astype(np.float64))
    np.testing.assert_array_equal(d32, d64)
    sdf = swept.SweptSdf(kr6, "detailed", 5e-4)
    np.testing.assert_array_equal(sdf.distance(motion, pts), d32)
    coarse = sdf.distance(motion, pts, query_tolerance=5e-3)
    assert np.all(coarse >= d32 - 5e-3 - 1e-9) and np.all(coarse <= d32 + 5e-3 + 1e-9)
    np.testing.assert_allclose(swept.swept_sdf(kr6, motion, pts.tolist()), d64)


def test_swept_sdf_array_errors(kr6):
    motion = swept.LinearMotion(np.zeros(6), np.full(6, 0.1))
    with pytest.raises(TypeError, match="float32 or float64"):
        swept.swept_sdf(kr6, motion, np.zeros((3, 3), np.int32))
    with pytest.raises(ValueError, match=r"expected shape \(N, 3\), got \(3, 2\)"):
        swept.swept_sdf(kr6, motion, np.zeros((3, 2)))
    with pytest.raises(ValueError, match="C-contiguous"):
        swept.swept_sdf(kr6, motion, np.zeros((6, 3))[::2])
    with pytest.raises(ValueError, match="row 1 is not finite"):
        swept.swept_sdf(kr6, motion, np.array([[0, 0, 0], [np.inf, 0, 0]]))
    with pytest.raises(ValueError, match="tolerance"):
        swept.swept_sdf(kr6, motion, np.zeros((1, 3)), tolerance=-1)
    with pytest.raises(ValueError, match="detailed"):
        swept.SweptSdf(kr6, "fancy")


def test_swept_sdf_releases_the_gil(kr6):
    # While one thread computes ground truth, the main thread must keep running: the longest
    # pause between its loop iterations stays far below the call's duration.
    rng = np.random.default_rng(8)
    motion = swept.LinearMotion(random_q(kr6, rng), random_q(kr6, rng))
    # 60,000 points: about 0.9 s on this project's 2-core CI machine (20,000 took 0.28 s once the
    # ground truth got faster, below the 0.3 s the check needs to tell a stall from a short call).
    pts = rng.uniform([-1, -1, 0], [1, 1, 1.2], size=(60000, 3))
    worker = threading.Thread(target=swept.swept_sdf, args=(kr6, motion, pts))
    start = time.perf_counter()
    worker.start()
    last, longest = time.perf_counter(), 0.0
    while worker.is_alive():
        now = time.perf_counter()
        longest, last = max(longest, now - last), now
        time.sleep(0.001)
    duration = time.perf_counter() - start
    assert duration > 0.3, f"the call took only {duration:.3f} s: too short to tell"
    assert longest < 0.5 * duration, f"main thread stalled {longest:.3f} s of {duration:.3f} s"
