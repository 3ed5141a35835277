"""GccNn and Gcc0 against Algorithm 1 written again here in Python from the predictions and the
per-motion exact verdicts, on a box world with the shipped model and with a random network."""
import numpy as np
import pytest

import swept
from conftest import KR6_URDF, LINEAR_MODEL, stamped_random_network

MARGIN = 0.005


def algorithm1(predicted, free, margin, slack=0.0):
    """The paper's Algorithm 1 (slack 0): first loop in the given order over motions predicted >
    margin - slack, then the rest by descending prediction. Returns (motion or None, checked)."""
    checked = []
    for i, p in enumerate(predicted):
        if p > margin - slack:
            checked.append(i)
            if free[i]:
                return i, checked, False
    rest = sorted((i for i in range(len(predicted)) if predicted[i] <= margin - slack), key=lambda i: (-predicted[i], i))
    for i in rest:
        checked.append(i)
        if free[i]:
            return i, checked, True
    return None, checked, True


@pytest.fixture(scope="module")
def world(kr6):
    return swept.make_box_world(kr6, 11, goals=30)


@pytest.mark.parametrize("slack", [0.0, 0.005, 0.05])
@pytest.mark.parametrize("which", ["shipped", "random"])
def test_gcc_nn_is_algorithm_1(kr6, world, which, slack):
    net = swept.Network.load(str(LINEAR_MODEL)) if which == "shipped" else stamped_random_network(kr6, "linear", 41)
    ev = swept.CpuEvaluator(net)
    exact = swept.ExactChecker(kr6, world.scene)
    truth = [exact.check(m, "discrete", MARGIN) for m in world.motions]
    free = [r.free for r in truth]
    rows, owner = swept.network_rows(world.motions)
    predicted, _, _ = ev.evaluate(world.scene.points, rows)
    np.testing.assert_array_equal(owner, np.arange(len(world.motions)))

    gcc = swept.GccNn(exact, ev, margin=MARGIN, first_loop_slack=slack)
    out = gcc.run(world.motions, world.scene.points)
    np.testing.assert_array_equal(gcc.predictions, predicted)
    motion, checked, second = algorithm1(predicted, free, MARGIN, slack)
    assert out.motion == motion
    assert out.checked == checked and out.exact_checks == len(checked)
    assert out.second_loop == second
    assert out.network_calls == 1 and out.network_checks == len(world.motions)
    if motion is not None:
        assert out.clearance == pytest.approx(truth[motion].clearance, abs=1e-12)
        assert out.clearance > MARGIN
    assert out.total_seconds == pytest.approx(out.exact_seconds + out.network_seconds)

    per_motion = swept.GccNn(exact, ev, margin=MARGIN, network_call="per_motion", first_loop_slack=slack).run(
        world.motions, world.scene.points)
    assert per_motion.motion == motion and per_motion.checked == checked


def test_gcc0_checks_in_order(kr6, world):
    exact = swept.ExactChecker(kr6, world.scene)
    free = [exact.check(m, "discrete", MARGIN).free for m in world.motions]
    out = swept.Gcc0(exact, margin=MARGIN).run(world.motions)
    first = free.index(True) if True in free else None
    assert out.motion == first
    assert out.checked == list(range(first + 1 if first is not None else len(free)))
    assert out.network_checks == 0 and out.network_calls == 0


def test_no_free_motion_is_none(kr6):
    # A box around the whole arm: nothing can be free.
    scene = swept.Scene(points=np.zeros((1, 3), np.float32))
    scene.add_box([3.0, 3.0, 3.0])
    exact = swept.ExactChecker(kr6, scene)
    motions = [swept.LinearMotion(np.zeros(6), np.full(6, 0.1 * i)) for i in range(3)]
    out = swept.Gcc0(exact).run(motions)
    assert out.motion is None and out.clearance is None and out.exact_checks == 3
    ev = swept.CpuEvaluator(stamped_random_network(kr6, "linear", 42), threads=1)
    out = swept.GccNn(exact, ev).run(motions, scene.points)
    assert out.motion is None and out.exact_checks == 3 and out.second_loop


def test_gcc_errors(kr6, world):
    exact = swept.ExactChecker(kr6, world.scene)
    ev = swept.CpuEvaluator(stamped_random_network(kr6, "linear", 43), threads=1)
    with pytest.raises(ValueError, match="margin"):
        swept.GccNn(exact, ev, margin=-0.1)
    with pytest.raises(ValueError, match="batch"):
        swept.GccNn(exact, ev, network_call="sometimes")
    with pytest.raises(ValueError, match="first_loop_slack"):
        swept.GccNn(exact, ev, first_loop_slack=-0.001)
    with pytest.raises(ValueError, match="discrete"):
        swept.Gcc0(exact, mode="quick")
    with pytest.raises(ValueError):
        swept.GccNn(exact, ev).run([], world.scene.points)
    with pytest.raises(TypeError, match="cloud: expected a float32"):
        swept.GccNn(exact, ev).run(world.motions, world.scene.points.astype(np.float64))


def test_objects_outlive_their_python_names(kr6, world):
    # GccNn keeps its checker and evaluator alive; the checker keeps the robot alive.
    robot = swept.RobotModel.from_urdf(str(KR6_URDF))
    gcc = swept.GccNn(swept.ExactChecker(robot, world.scene),
                      swept.CpuEvaluator(stamped_random_network(kr6, "linear", 44), threads=1))
    del robot
    import gc
    gc.collect()
    assert gcc.run(world.motions[:3], world.scene.points).exact_checks >= 1


def test_help_explains_gcc_nn():
    doc = swept.GccNn.__doc__
    for words in ("Algorithm 1", "margin", "first loop", "second loop", "exact checker", "predictions"):
        assert words in doc
    assert "Returns" in swept.GccNn.run.__doc__ or "GccOutcome" in swept.GccNn.run.__doc__ or "class doc" in swept.GccNn.run.__doc__
