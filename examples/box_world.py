#!/usr/bin/env python3
"""A box world (the paper's section VI-C) built and solved from Python.

Builds scene SEED the way `swept-bench boxworld --seed SEED` does, predicts every motion's
clearance with the shipped network, checks every motion with FCL, runs GCC-NN and GCC0 on the
given order, and draws predicted against exact clearance (PNG).

    PYTHONPATH=build/python /usr/bin/python3 examples/box_world.py --out box_world.png
"""
import argparse
import pathlib
import time

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import swept  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parents[1]


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robot", default=str(ROOT / "assets/robots/kr6r900/kr6r900.urdf"))
    ap.add_argument("--model", default=str(ROOT / "assets/models/kr6r900_linear.safetensors"))
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--goals", type=int, default=100)
    ap.add_argument("--margin", type=float, default=0.005, help="e (m): free means clearance > e")
    ap.add_argument("--out", default="box_world.png")
    a = ap.parse_args()

    robot = swept.RobotModel.from_urdf(a.robot)
    world = swept.make_box_world(robot, a.seed, goals=a.goals)
    scene = world.scene
    print(f"scene {a.seed}: {len(scene.boxes)} boxes, {len(scene.points)} surface points, {len(world.motions)} motions")

    net = swept.CpuEvaluator(swept.Network.load(a.model))
    rows, _ = swept.network_rows(world.motions)
    t = time.perf_counter()
    predicted, argmin, _ = net.evaluate(scene.points, rows)
    print(f"network ({net.name}): {len(rows)} motions x {len(scene.points)} points in {time.perf_counter() - t:.3f} s")

    exact = swept.ExactChecker(robot, scene)
    t = time.perf_counter()
    results = [exact.check(m, "discrete", a.margin) for m in world.motions]
    print(f"exact ({exact.describe()}): {len(results)} motions in {time.perf_counter() - t:.3f} s")
    clearance = np.array([r.clearance for r in results])
    free = clearance > a.margin
    pred_free = predicted > a.margin
    print(f"free {free.mean():.1%}; at {a.margin * 1e3:.0f} mm the network is right on {np.mean(pred_free == free):.1%}, "
          f"false negatives (predicted free, collides) {np.mean(pred_free & ~free):.1%}")

    nn = swept.GccNn(exact, net, margin=a.margin).run(world.motions, scene.points)
    g0 = swept.Gcc0(exact, margin=a.margin).run(world.motions)
    for name, o in (("GCC-NN", nn), ("GCC0", g0)):
        found = f"motion {o.motion} (clearance {o.clearance * 1e3:.1f} mm)" if o.motion is not None else "no free motion"
        print(f"{name}: {found} after {o.exact_checks} exact checks, {o.total_seconds * 1e3:.1f} ms")
    if nn.motion is not None:
        assert results[nn.motion].free, "GCC-NN returned a motion the exact checker does not call free"

    fig, ax = plt.subplots(figsize=(5.5, 5))
    ax.scatter(clearance[free] * 1e3, predicted[free] * 1e3, s=14, c="tab:green", label="free (exact)")
    ax.scatter(clearance[~free] * 1e3, predicted[~free] * 1e3, s=14, c="tab:red", label="collides (exact)")
    lo = min(clearance.min(), predicted.min()) * 1e3
    hi = max(clearance.max(), predicted.max()) * 1e3
    ax.plot([lo, hi], [lo, hi], "k-", lw=0.8, label="predicted = exact")
    ax.axhline(a.margin * 1e3, color="grey", ls="--", lw=0.8)
    ax.axvline(a.margin * 1e3, color="grey", ls="--", lw=0.8)
    if nn.motion is not None:
        ax.scatter([clearance[nn.motion] * 1e3], [predicted[nn.motion] * 1e3], s=90, facecolors="none",
                   edgecolors="k", label=f"GCC-NN's pick (motion {nn.motion})")
    ax.set_xlabel("exact clearance, FCL discrete (mm)")
    ax.set_ylabel("predicted clearance, network (mm)")
    ax.set_title(f"box world seed {a.seed}: {len(world.motions)} linear motions")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(a.out, dpi=120)
    print(f"wrote {a.out}")


if __name__ == "__main__":
    main()
