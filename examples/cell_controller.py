#!/usr/bin/env python3
"""A robot cell controller calling sweptd: upload the cell's scene once, then each cycle ask for
the first collision-free motion among candidate goals and move there.

Start the daemon first (build/bin/sweptd serves the shipped models on partition "swept"), then

    PYTHONPATH=build/python /usr/bin/python3 examples/cell_controller.py --cycles 5

Every refusal comes back as swept.ServiceError with the service's code and message.
"""
import argparse
import pathlib
import sys

import numpy as np

import swept

ROOT = pathlib.Path(__file__).resolve().parents[1]


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robot", default=str(ROOT / "assets/robots/kr6r900/kr6r900.urdf"))
    ap.add_argument("--partition", default="swept")
    ap.add_argument("--domain", type=int, default=0)
    ap.add_argument("--cycles", type=int, default=5)
    ap.add_argument("--candidates", type=int, default=16, help="candidate goals per cycle")
    ap.add_argument("--margin", type=float, default=0.005)
    ap.add_argument("--seed", type=int, default=7)
    a = ap.parse_args()

    robot = swept.RobotModel.from_urdf(a.robot)
    client = swept.Client(domain=a.domain, partition=a.partition, client_id="example-cell", connect_timeout=10.0)
    if not client.wait_for_service(10.0):
        sys.exit(f"no sweptd on domain {a.domain}, partition {a.partition!r}")
    info = client.info()
    print(f"sweptd: {info.device}; models {[m.name for m in info.models]}; exact checker {info.exact_checker}")

    # The cell: the box world of this seed stands in for a camera cloud and the fixtures' boxes.
    world = swept.make_box_world(robot, a.seed, goals=1)
    client.upload("cell", world.scene, replace=True)
    rng = np.random.default_rng(a.seed)
    q = world.start
    for cycle in range(a.cycles):
        goals = rng.uniform(robot.sampling_lower, robot.sampling_upper, size=(a.candidates, robot.dof))
        motions = [swept.LinearMotion(q, g) for g in goals]
        try:
            answer = client.find_first_free("cell", motions, a.margin)
        except swept.ServiceError as e:
            print(f"cycle {cycle}: refused ({e.code}): {e.message}")
            continue
        if not answer.found:
            print(f"cycle {cycle}: none of {len(motions)} candidates is free; staying "
                  f"({answer.exact_checks} exact checks)")
            continue
        print(f"cycle {cycle}: motion {answer.motion_index} free, exact clearance {answer.exact_clearance * 1e3:.1f} mm "
              f"(predicted {answer.predicted_clearance * 1e3:.1f} mm), {answer.exact_checks} exact checks, "
              f"network {answer.network_ms:.1f} ms, exact {answer.exact_ms:.1f} ms")
        q = goals[answer.motion_index]
    client.drop("cell")


if __name__ == "__main__":
    main()
