"""Network and evaluators against the NumPy reference of the safetensors file (float64), the C++
double-precision oracle, and the array rules."""
import os

import numpy as np
import pytest

import reference
import swept
from conftest import LINEAR_MODEL, random_q, stamped_random_network


@pytest.fixture(scope="module")
def small_net(kr6, tmp_path_factory):
    net = stamped_random_network(kr6, "linear", 21)
    path = tmp_path_factory.mktemp("net") / "small.safetensors"
    net.save(str(path))
    return net, reference.SafetensorsNetwork(path)


def cloud(rng, n):
    return rng.uniform([-1, -1, 0], [1, 1, 1.2], size=(n, 3)).astype(np.float32)


def batch(robot, rng, k):
    return np.concatenate([random_q(robot, rng, k), random_q(robot, rng, k)], axis=1).astype(np.float32)


def check_against_reference(result, ref, points, motions, atol):
    clearance, argmin, all_d = result
    k, n = len(motions), len(points)
    assert clearance.shape == (k,) and clearance.dtype == np.float32
    assert argmin.shape == (k,) and argmin.dtype == np.int32
    assert all_d.shape == (k, n) and all_d.dtype == np.float32
    dof = motions.shape[1] // 2
    for i, m in enumerate(motions):
        expected = ref(points, m[:dof].astype(np.float64), m[dof:].astype(np.float64))
        np.testing.assert_allclose(all_d[i], expected, atol=atol)
        assert clearance[i] == all_d[i].min()
        assert all_d[i][argmin[i]] == clearance[i] and argmin[i] == np.argmin(all_d[i])


def test_cpu_evaluator_matches_the_file_reference(kr6, small_net):
    net, ref = small_net
    rng = np.random.default_rng(22)
    points, motions = cloud(rng, 300), batch(kr6, rng, 5)
    ev = swept.CpuEvaluator(net, threads=1)
    assert "cpu" in ev.name
    result = ev.evaluate(points, motions, all_distances=True)
    check_against_reference(result, ref, points, motions, atol=1e-5)
    # Without all_distances: the same minima, no (K, N) array.
    clearance, argmin, none = ev.evaluate(points, motions)
    assert none is None
    np.testing.assert_array_equal(clearance, result[0])
    np.testing.assert_array_equal(argmin, result[1])


def test_evaluate_reference_is_the_numpy_reference(kr6, small_net):
    net, ref = small_net
    rng = np.random.default_rng(23)
    p, q0, q1 = cloud(rng, 1)[0].astype(np.float64), random_q(kr6, rng), random_q(kr6, rng)
    assert swept.evaluate_reference(net, p, q0, q1) == pytest.approx(ref(p[None], q0, q1)[0], abs=1e-9)


def test_all_distances_take_over_the_cpp_buffer(kr6, small_net):
    net, _ = small_net
    rng = np.random.default_rng(24)
    _, _, all_d = swept.CpuEvaluator(net, threads=1).evaluate(cloud(rng, 10), batch(kr6, rng, 2), all_distances=True)
    assert not all_d.flags.owndata and all_d.base is not None and all_d.flags.c_contiguous


def test_shipped_model_loads_and_matches_the_reference(kr6):
    net = swept.Network.load(str(LINEAR_MODEL))
    assert (net.robot_hash, net.motion_type, net.dof) == (kr6.urdf_hash, "linear", 6)
    assert (net.blocks, net.width) == (5, 512) and not net.fp16_weights
    net.require_compatible(kr6.urdf_hash, "linear")
    with pytest.raises(ValueError, match="spline"):
        net.require_compatible(kr6.urdf_hash, "spline")
    fp16 = swept.Network.load(str(LINEAR_MODEL).replace(".safetensors", "_fp16.safetensors"))
    assert fp16.fp16_weights
    rng = np.random.default_rng(25)
    points, motions = cloud(rng, 64), batch(kr6, rng, 2)
    result = swept.CpuEvaluator(net).evaluate(points, motions, all_distances=True)
    # fp32 GEMMs over 5 blocks of width 512 against float64: tens of micrometres.
    check_against_reference(result, reference.SafetensorsNetwork(LINEAR_MODEL), points, motions, atol=1e-4)


@pytest.mark.skipif(not swept.CpuEvaluator.bf16_supported(), reason="this CPU has no AVX512_BF16")
def test_bf16_stays_close_to_fp32(kr6, small_net):
    net, _ = small_net
    rng = np.random.default_rng(26)
    points, motions = cloud(rng, 200), batch(kr6, rng, 3)
    c32, _, _ = swept.CpuEvaluator(net, "fp32", 1).evaluate(points, motions)
    c16, _, _ = swept.CpuEvaluator(net, "bf16", 1).evaluate(points, motions)
    np.testing.assert_allclose(c16, c32, atol=5e-3)


def test_evaluate_array_errors(kr6, small_net):
    net, _ = small_net
    ev = swept.CpuEvaluator(net, threads=1)
    rng = np.random.default_rng(27)
    points, motions = cloud(rng, 20), batch(kr6, rng, 2)
    with pytest.raises(TypeError, match=r"points: expected a float32 array of shape \(N, 3\), got float64"):
        ev.evaluate(points.astype(np.float64), motions)
    with pytest.raises(TypeError, match="motions: expected a float32"):
        ev.evaluate(points, motions.astype(np.float64))
    with pytest.raises(ValueError, match=r"points: expected shape \(N, 3\), got \(20, 4\)"):
        ev.evaluate(np.zeros((20, 4), np.float32), motions)
    with pytest.raises(ValueError, match=r"got \(60,\)"):
        ev.evaluate(points.reshape(-1), motions)
    with pytest.raises(ValueError, match="C-contiguous"):
        ev.evaluate(np.asfortranarray(points), motions)
    with pytest.raises(ValueError, match="C-contiguous"):
        ev.evaluate(points, np.zeros((4, 12), np.float32)[::2])
    # Checked by the C++ evaluator: its messages come through unchanged.
    with pytest.raises(ValueError, match="12"):
        ev.evaluate(points, np.zeros((2, 11), np.float32))
    bad = motions.copy()
    bad[1, 3] = np.nan
    with pytest.raises(ValueError, match="1"):
        ev.evaluate(points, bad)
    with pytest.raises(ValueError):
        ev.evaluate(np.zeros((0, 3), np.float32), motions)
    # The evaluator stays usable after refusing.
    assert ev.evaluate(points, motions)[0].shape == (2,)
    with pytest.raises(ValueError, match="fp32"):
        swept.CpuEvaluator(net, "fp8")


def test_network_random_refuses_bad_sizes():
    with pytest.raises(ValueError, match="dof >= 1"):
        swept.Network.random(-1, 8, 1, 1)
    with pytest.raises(ValueError, match="width=0"):
        swept.Network.random(6, 0, 1, 1)


def test_network_files_refused_with_the_cpp_message(tmp_path):
    with pytest.raises(ValueError, match="missing.safetensors"):
        swept.Network.load(str(tmp_path / "missing.safetensors"))
    junk = tmp_path / "junk.safetensors"
    junk.write_bytes(b"\x10\x00\x00\x00\x00\x00\x00\x00{not json}......")
    with pytest.raises(ValueError, match="junk.safetensors"):
        swept.Network.load(str(junk))


def test_network_rows_one_per_segment(kr6):
    rng = np.random.default_rng(28)
    a, b, c = random_q(kr6, rng), random_q(kr6, rng), random_q(kr6, rng)
    motions = [swept.LinearMotion(a, b), swept.CompositeMotion([swept.LinearMotion(a, b), swept.SplineMotion(b, c)])]
    rows, owner = swept.network_rows(motions)
    assert rows.shape == (3, 12) and rows.dtype == np.float32
    np.testing.assert_array_equal(owner, [0, 1, 1])
    np.testing.assert_array_equal(rows[2], np.concatenate([b, c]).astype(np.float32))


def vulkan_devices():
    if not swept.HAVE_VULKAN:
        return []
    try:
        return swept.VkEngine.list_devices()
    except RuntimeError:
        return []


@pytest.mark.skipif(not vulkan_devices(), reason="no Vulkan device (swept built without Vulkan, or no ICD)")
@pytest.mark.parametrize("precision,atol", [("fp32", 1e-5), ("fp16", 5e-4)])
def test_vk_engine_matches_the_file_reference(kr6, small_net, precision, atol):
    # Tiny sizes: lavapipe runs the shaders on the CPU (PLATFORM.md). This network's outputs
    # reach about 0.1 m; fp16 activations (about 1e-3 relative) gave 7e-5 m on lavapipe.
    net, ref = small_net
    rng = np.random.default_rng(29)
    points, motions = cloud(rng, 64), batch(kr6, rng, 3)
    engine = swept.VkEngine(net, precision=precision)
    assert engine.info["device_name"]
    check_against_reference(engine.evaluate(points, motions, all_distances=True), ref, points, motions, atol=atol)
    with pytest.raises(TypeError, match="float32"):
        engine.evaluate(points.astype(np.float64), motions)
