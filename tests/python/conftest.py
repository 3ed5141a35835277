"""Shared fixtures: the shipped KR6 and its independent URDF reference, fixed seeds."""
import os
import pathlib

import numpy as np
import pytest

import reference
import swept

SOURCE = pathlib.Path(os.environ.get("SWEPT_SOURCE_DIR", pathlib.Path(__file__).resolve().parents[2]))
ASSETS = pathlib.Path(os.environ.get("SWEPT_ASSETS_DIR", SOURCE / "assets"))
BIN = pathlib.Path(os.environ.get("SWEPT_BIN_DIR", SOURCE / "build" / "bin"))
KR6_URDF = ASSETS / "robots" / "kr6r900" / "kr6r900.urdf"
LINEAR_MODEL = ASSETS / "models" / "kr6r900_linear.safetensors"


@pytest.fixture(scope="session")
def kr6():
    return swept.RobotModel.from_urdf(str(KR6_URDF))


@pytest.fixture(scope="session")
def kr6_urdf():
    return reference.Urdf(KR6_URDF)


def random_q(robot, rng, n=None):
    """Configurations drawn uniformly within the sampling range, (dof,) or (n, dof)."""
    lo, hi = robot.sampling_lower, robot.sampling_upper
    return rng.uniform(lo, hi, size=(robot.dof,) if n is None else (n, robot.dof))


def stamped_random_network(robot, motion_type, seed, width=32, blocks=2):
    """A random network carrying the robot's URDF hash, as the C++ integration test makes them."""
    net = swept.Network.random(robot.dof, width, blocks, seed)
    net.robot = robot.name
    net.robot_hash = robot.urdf_hash
    net.motion_type = motion_type
    net.training = '{"epochs": 0, "note": "random weights for tests"}'
    return net
