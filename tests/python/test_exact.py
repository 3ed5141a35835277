"""Scene and ExactChecker: FCL against the independent primitive SDF (tiny boxes as probe
points), against swept-bench on the same box world, and the scene's input checks."""
import re
import subprocess

import numpy as np
import pytest

import reference
import swept
from conftest import BIN, KR6_URDF, random_q

PROBE = 1e-3  # side of the cube that stands in for a point (m)


def probe_scene(points):
    scene = swept.Scene(points=np.asarray(points, np.float32), description="probes")
    for p in points:
        pose = np.eye(4)
        pose[:3, 3] = p
        scene.add_box([PROBE] * 3, pose)
    return scene


def test_distance_matches_the_primitive_sdf(kr6, kr6_urdf):
    # One probe cube per checker, outside the robot: FCL's distance to the cube lies within half
    # its diagonal of the NumPy signed distance to the probe's centre.
    rng = np.random.default_rng(31)
    checked = 0
    for _ in range(40):
        q = random_q(kr6, rng)
        p = rng.uniform([-0.8, -0.8, 0.1], [0.8, 0.8, 1.0])
        expected = reference.robot_sdf(kr6_urdf, q, p[None])[0]
        if expected < 0.01:
            continue
        checker = swept.ExactChecker(kr6, probe_scene([p]))
        d = checker.distance(q)
        assert expected - PROBE * np.sqrt(3) / 2 - 1e-6 <= d <= expected + 1e-6
        assert not checker.collides(q)
        checked += 1
    assert checked >= 10


def test_a_probe_inside_the_robot_collides(kr6, kr6_urdf):
    q = np.array([0.2, -0.8, 0.9, 0.0, 0.4, 0.0])
    X = kr6_urdf.fk(q)["link_2"] @ kr6_urdf.collision[[c[0] for c in kr6_urdf.collision].index("link_2")][1]
    p = X[:3, 3]  # the centre of the upper arm's box
    assert reference.robot_sdf(kr6_urdf, q, p[None])[0] < -0.03
    checker = swept.ExactChecker(kr6, probe_scene([p]))
    assert checker.collides(q) and checker.distance(q) <= 0


def test_discrete_check_is_the_minimum_over_the_steps(kr6, kr6_urdf):
    rng = np.random.default_rng(32)
    q0, q1 = random_q(kr6, rng), random_q(kr6, rng)
    motion = swept.LinearMotion(q0, q1)
    qs = swept.Path(kr6, motion).discretize(200)
    # A probe near the motion's path, outside it along the whole motion.
    probes = rng.uniform([-0.8, -0.8, 0.1], [0.8, 0.8, 1.0], size=(200, 3))
    sd = np.array([reference.robot_sdf(kr6_urdf, q, probes) for q in qs])  # (201, 200)
    ok = np.where((sd.min(axis=0) > 0.02) & (sd.min(axis=0) < 0.15))[0]
    assert len(ok) > 0
    p = probes[ok[0]]
    checker = swept.ExactChecker(kr6, probe_scene([p]))
    r = checker.check(motion, "discrete", 0.005)
    assert r.mode == "discrete" and r.configurations == 201
    expected = sd[:, ok[0]]
    assert expected.min() - PROBE - 1e-6 <= r.clearance <= expected.min() + 1e-6
    assert r.free == (r.clearance > 0.005)
    assert abs(expected[r.critical_step] - expected.min()) < 2 * PROBE
    # Decision gives the same verdict without a clearance; certified never calls free more.
    d = checker.check(motion, "decision", 0.005)
    assert d.free == r.free and d.clearance is None
    c = checker.check(motion, "certified", 0.005)
    assert not c.free or r.free
    if c.free:
        iv = c.certificate.intervals
        assert iv[0, 0] == 0 and iv[-1, 1] == 1 and np.all(iv[1:, 0] == iv[:-1, 1])
        assert c.certificate.min_lower_bound > 0.005


def test_box_mesh_and_box_give_the_same_distance(kr6):
    # A closed convex mesh is a solid, like the box it describes.
    size = np.array([0.2, 0.1, 0.3])
    pose = np.eye(4)
    pose[:3, :3] = np.array([[0, -1, 0], [1, 0, 0], [0, 0, 1]])
    pose[:3, 3] = [0.5, 0.3, 0.4]
    v = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float) * size / 2
    # Counter-clockwise seen from outside.
    t = np.array([[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
                  [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]])
    boxes, meshes = swept.Scene(), swept.Scene()
    boxes.add_box(size, pose)
    meshes.add_mesh(v, t, pose, "cube")
    assert len(meshes.meshes) == 1 and meshes.meshes[0][3] == "cube"
    np.testing.assert_allclose(boxes.boxes[0][1], pose)
    a, b = swept.ExactChecker(kr6, boxes), swept.ExactChecker(kr6, meshes)
    for q in random_q(kr6, np.random.default_rng(33), 5):
        assert a.distance(q) == pytest.approx(b.distance(q), abs=1e-6)


def test_box_world_matches_swept_bench(kr6):
    # The same scene (seed), checker and margin as `swept-bench boxworld --oracle`: the share of
    # free motions must be the bench's to the motion.
    seed, goals = 5, 20
    out = subprocess.run([str(BIN / "swept-bench"), "boxworld", "--oracle", "--robot", str(KR6_URDF), "--scenes", "1",
                          "--goals", str(goals), "--seed", str(seed), "--permutations", "10"],
                         check=True, capture_output=True, text=True, timeout=120).stdout
    bench_free = float(re.search(r"\| collision-free motions \| ([0-9.]+) %", out).group(1))
    world = swept.make_box_world(kr6, seed, goals=goals)
    assert len(world.motions) == goals and len(world.scene.boxes) == 50
    assert world.scene.points.shape[1] == 3 and world.scene.points.dtype == np.float32
    checker = swept.ExactChecker(kr6, world.scene)
    free = [checker.check(m, "discrete", 0.005).free for m in world.motions]
    assert 100.0 * sum(free) / goals == pytest.approx(bench_free, abs=0.05)
    # The start was drawn collision-free (BoxWorldOptions::collision_free_start).
    assert checker.distance(world.start) > 0.005


def test_scene_and_checker_errors(kr6):
    s = swept.Scene()
    with pytest.raises(ValueError, match="rotation"):
        s.add_box([0.1, 0.1, 0.1], np.diag([2.0, 1, 1, 1]))
    with pytest.raises(ValueError, match=r"4x4"):
        s.add_box([0.1, 0.1, 0.1], np.eye(3))
    with pytest.raises(ValueError, match="3 values"):
        s.add_box([0.1, 0.1])
    s.add_box([0.1, -0.1, 0.1])
    with pytest.raises(ValueError, match="box 0"):
        s.validate()
    with pytest.raises(ValueError, match="box 0"):
        swept.ExactChecker(kr6, s)
    with pytest.raises(ValueError, match="indexes vertex 7"):
        swept.Scene().add_mesh(np.zeros((3, 3)), np.array([[0, 1, 7]]))
    with pytest.raises(TypeError, match="float64"):
        swept.Scene().add_mesh(np.zeros((3, 3), np.float32), np.array([[0, 1, 2]]))
    with pytest.raises(TypeError, match="triangles: expected a int64"):
        swept.Scene().add_mesh(np.zeros((3, 3)), np.array([[0, 1, 2]], np.float64))
    # Triangles as Scene.meshes returns them (int32) are taken back.
    again = swept.Scene()
    again.add_mesh(np.zeros((3, 3)) + np.eye(3), np.array([[0, 1, 2]], np.int32))
    assert again.meshes[0][1].tolist() == [[0, 1, 2]]
    with pytest.raises(TypeError, match="points: expected a float32"):
        swept.Scene(points=np.zeros((3, 3)))
    good = swept.Scene()
    good.add_box([0.1, 0.1, 0.1], None)
    checker = swept.ExactChecker(kr6, good)
    with pytest.raises(ValueError, match="mode|discrete"):
        checker.check(swept.LinearMotion(np.zeros(6), np.zeros(6)), "sideways", 0.0)
    with pytest.raises(ValueError, match="margin"):
        checker.check(swept.LinearMotion(np.zeros(6), np.zeros(6)), "discrete", -1.0)
    with pytest.raises(ValueError, match="obstacles"):
        swept.ExactChecker(kr6, good, scene_geometry="voxels")
    with pytest.raises(ValueError, match="points"):
        swept.ExactChecker(kr6, good, scene_geometry="point_cloud")
