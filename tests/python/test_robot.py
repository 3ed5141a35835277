"""RobotModel and forward kinematics against an independent FK written from the URDF XML."""
import numpy as np
import pytest

import swept
from conftest import ASSETS, KR6_URDF, random_q


def test_model_matches_the_urdf(kr6, kr6_urdf):
    assert kr6.name == "kr6r900"
    assert kr6.dof == 6
    assert kr6.joint_names == kr6_urdf.active
    assert sorted(kr6.link_names) == sorted(kr6_urdf.links)
    lo, hi = kr6.limits
    assert lo.shape == (6,) and hi.shape == (6,)
    # A1 +-170 degrees, A2 -190/+45 (the URDF's limits).
    np.testing.assert_allclose(np.degrees([lo[0], hi[0], lo[1], hi[1]]), [-170, 170, -190, 45], atol=1e-6)
    assert kr6.link_names[kr6.flange_link] == "flange"
    assert len(kr6.urdf_hash) == 16


def test_forward_kinematics_matches_urdf_reference(kr6, kr6_urdf):
    rng = np.random.default_rng(1)
    for q in random_q(kr6, rng, 20):
        X = kr6.forward_kinematics(q)
        assert X.shape == (len(kr6.link_names), 4, 4) and X.dtype == np.float64
        ref = kr6_urdf.fk(q)
        for i, name in enumerate(kr6.link_names):
            np.testing.assert_allclose(X[i], ref[name], atol=1e-12, err_msg=name)


def test_forward_kinematics_zero_pose_is_the_stretched_arm(kr6):
    # 25 + 455 + 420 + 80 mm forward, 400 + 35 mm up (the published dimensions).
    X = kr6.forward_kinematics(np.zeros(6))
    np.testing.assert_allclose(X[kr6.flange_link][:3, 3], [0.98, 0, 0.435], atol=1e-12)


def test_batch_forward_kinematics_equals_single(kr6):
    q = random_q(kr6, np.random.default_rng(2), 5)
    batch = kr6.forward_kinematics(q)
    assert batch.shape == (5, len(kr6.link_names), 4, 4)
    for i in range(5):
        np.testing.assert_array_equal(batch[i], kr6.forward_kinematics(q[i]))


def test_forward_kinematics_refuses_bad_input(kr6):
    with pytest.raises(ValueError, match=r"expected shape \(6,\)"):
        kr6.forward_kinematics(np.zeros(5))
    with pytest.raises(ValueError, match="joint_a3.*not finite"):
        kr6.forward_kinematics([0, 0, np.nan, 0, 0, 0])
    with pytest.raises(TypeError, match="sequence of numbers"):
        kr6.forward_kinematics("abc")


def test_check_configuration_carries_the_cpp_message(kr6):
    kr6.check_configuration(np.zeros(6))
    with pytest.raises(ValueError, match="joint_a1") as e:
        kr6.check_configuration([9, 0, 0, 0, 0, 0])
    assert "limit" in str(e.value)
    with pytest.raises(ValueError, match="6"):
        kr6.check_configuration([0, 0, 0])


def test_bad_urdf_is_a_value_error_naming_the_file(tmp_path):
    with pytest.raises(ValueError, match="nonexistent.urdf"):
        swept.RobotModel.from_urdf(str(tmp_path / "nonexistent.urdf"))
    bad = tmp_path / "bad.urdf"
    bad.write_text("<robot name='x'><link name='a'/><joint name='j' type='revolute'><parent link='a'/>"
                   "<child link='b'/></joint><link name='b'/></robot>")
    with pytest.raises(ValueError, match="bad.urdf"):
        swept.RobotModel.from_urdf(str(bad))


def test_package_paths_find_the_gripper_meshes():
    # kr6r900_gripper.urdf names its palm mesh package://kr6r900/...; the package is the folder
    # assets/robots/kr6r900, found through package_paths (and, without it, through the URDF's
    # ancestors).
    urdf = str(KR6_URDF.with_name("kr6r900_gripper.urdf"))
    with_path = swept.RobotModel.from_urdf(urdf, package_paths=[str(ASSETS / "robots")])
    without = swept.RobotModel.from_urdf(urdf)
    assert with_path.urdf_hash == without.urdf_hash
    assert with_path.dof >= 6
    X = with_path.forward_kinematics(np.zeros(with_path.dof))
    assert X.shape[0] == len(with_path.link_names)
