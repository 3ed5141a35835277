"""Client round trips against sweptd over loopback DDS: answers compared with the in-process
library on the same network file, cloud and boxes; every refusal raised as ServiceError with the
service's code. Bounded: small random networks, hundreds of points, timeouts of seconds."""
import os

import numpy as np
import pytest

import swept
from conftest import random_q, stamped_random_network
from daemon import sweptd

MARGIN = 0.005


@pytest.fixture(scope="module")
def service(kr6, tmp_path_factory):
    tmp = tmp_path_factory.mktemp("service")
    lin, spl = tmp / "lin.safetensors", tmp / "spl.safetensors"
    stamped_random_network(kr6, "linear", 51).save(str(lin))
    stamped_random_network(kr6, "spline", 52).save(str(spl))
    partition = f"swept-py-{os.getpid()}"
    with sweptd(tmp, [("lin", lin), ("spl", spl)], partition) as proc:
        client = swept.Client(partition=partition, client_id="py-test", connect_timeout=10.0, request_timeout=20.0)
        assert client.wait_for_service(10.0), "sweptd was not discovered on loopback within 10 s"
        yield dict(client=client, lin=swept.Network.load(str(lin)), spl=swept.Network.load(str(spl)),
                   partition=partition, proc=proc)
        del client


@pytest.fixture(scope="module")
def world(kr6):
    return swept.make_box_world(kr6, 21, goals=12, boxes=30)


def test_info_names_the_models(service):
    info = service["client"].info()
    assert sorted(m.name for m in info.models) == ["lin", "spl"]
    assert {m.motion_type for m in info.models} == {"linear", "spline"}
    assert all(m.dof == 6 and m.architecture for m in info.models)
    assert "cpu" in info.device
    assert info.points_per_scene_limit == 20000 and info.motions_per_request_limit == 256


def test_evaluate_gives_the_in_process_answers(kr6, service, world):
    client = service["client"]
    up = client.upload("bin", world.scene, replace=True)
    assert up.points == len(world.scene.points)
    rng = np.random.default_rng(53)
    a, b, c = random_q(kr6, rng), random_q(kr6, rng), random_q(kr6, rng)
    motions = world.motions[:4] + [swept.CompositeMotion([swept.LinearMotion(a, b), swept.LinearMotion(b, c)])]
    answer = client.evaluate("bin", motions)
    assert answer.clearance.shape == (5,) and answer.clearance.dtype == np.float32
    rows, owner = swept.network_rows(motions)
    local, argmin, _ = swept.CpuEvaluator(service["lin"], threads=1).evaluate(world.scene.points, rows)
    for k in range(len(motions)):
        mine = local[owner == k]
        assert answer.clearance[k] == pytest.approx(mine.min(), abs=1e-5)
        seg = answer.segment_index[k]
        assert argmin[owner == k][seg] == answer.point_index[k] or abs(mine[seg] - mine.min()) < 1e-5
        np.testing.assert_array_equal(answer.point[k], world.scene.points[answer.point_index[k]])


def test_points_only_upload_and_spline_model(kr6, service):
    client = service["client"]
    cloud = np.random.default_rng(54).uniform([-1, -1, 0], [1, 1, 1.2], size=(200, 3)).astype(np.float32)
    client.upload("cloud", cloud, replace=True)
    q0 = np.array([0.3, -1.2, 1.4, 0.2, 0.6, 0.1])
    motion = swept.SplineMotion(q0, q0 + np.array([0.25, 0.15, -0.2, 0.1, -0.15, 0.2]))
    answer = client.evaluate("cloud", [motion])
    rows, _ = swept.network_rows([motion])
    local, _, _ = swept.CpuEvaluator(service["spl"], threads=1).evaluate(cloud, rows)
    assert answer.clearance[0] == pytest.approx(local[0], abs=1e-5)


def test_find_first_free_is_the_local_gcc_nn(kr6, service, world):
    client = service["client"]
    client.upload("world", world.scene, replace=True)
    answer = client.find_first_free("world", world.motions, MARGIN)
    local = swept.GccNn(swept.ExactChecker(kr6, world.scene), swept.CpuEvaluator(service["lin"], threads=1),
                        margin=MARGIN).run(world.motions, world.scene.points)
    assert local.motion is not None, "seed 21 has a free motion (found after 4 checks when written)"
    assert answer.found
    assert answer.motion_index == local.motion
    assert answer.exact_checks == local.exact_checks
    if local.motion is not None:
        assert answer.exact_clearance == pytest.approx(local.clearance, abs=1e-9)


def test_refusals_are_service_errors_with_codes(kr6, service, world):
    client = service["client"]
    with pytest.raises(swept.ServiceError) as e:
        client.evaluate("no-such-scene", world.motions[:1])
    assert e.value.code == "not_found" and "no-such-scene" in e.value.message
    assert isinstance(e.value, RuntimeError) and str(e.value).startswith("not_found: ")
    client.upload("dup", world.scene, replace=True)
    with pytest.raises(swept.ServiceError) as e:
        client.upload("dup", world.scene)
    assert e.value.code == "already_exists"
    with pytest.raises(swept.ServiceError) as e:
        client.evaluate("dup", [swept.LinearMotion([9, 0, 0, 0, 0, 0], np.zeros(6))])
    assert e.value.code == "invalid_argument" and "joint_a1" in e.value.message
    with pytest.raises(swept.ServiceError) as e:
        client.evaluate("dup", world.motions[:1], model="no-such-model")
    assert e.value.code == "not_found"
    client.drop("dup")
    with pytest.raises(swept.ServiceError) as e:
        client.drop("dup")
    assert e.value.code == "not_found"
    with pytest.raises(TypeError, match="float32"):
        client.upload("x", np.zeros((3, 3)))


def test_a_client_in_another_partition_gets_no_reply(service, world):
    lonely = swept.Client(partition=service["partition"] + "-elsewhere", connect_timeout=0.2, request_timeout=0.3,
                          reply_grace=0.2)
    assert not lonely.wait_for_service(0.2)
    with pytest.raises(swept.ServiceError) as e:
        lonely.info()
    assert e.value.code == "no_reply"
    with pytest.raises(ValueError, match="connect_timeout"):
        swept.Client(connect_timeout=-1)
