#!/usr/bin/env python3
"""Generates the gripper's mesh files (ASCII STL), so that the robot we ship exercises mesh loading.

Run from this folder: ./make_meshes.py. Deterministic; the output is committed.
The palm is a block of 90 x 140 x 50 mm (x, y, z; z is the tool direction, the flange face at
z = 0) whose far edges are chamfered by 10 mm, in metres.
"""
import itertools


def chamfered_block(sx, sy, sz, c):
    # Vertices of the convex block: the flange face full size, the far face shrunk by the chamfer.
    near = [(x * sx / 2, y * sy / 2, 0.0) for x, y in itertools.product((-1, 1), repeat=2)]
    mid = [(x * sx / 2, y * sy / 2, sz - c) for x, y in itertools.product((-1, 1), repeat=2)]
    far = [(x * (sx / 2 - c), y * (sy / 2 - c), sz) for x, y in itertools.product((-1, 1), repeat=2)]
    v = near + mid + far
    # Index order per ring: (-,-), (-,+), (+,-), (+,+); walk each ring counter-clockwise from +z.
    ring = [0, 2, 3, 1]
    faces = []
    faces += [(ring[0], ring[2], ring[1]), (ring[0], ring[3], ring[2])]  # flange face, normal -z
    for lo, hi in ((0, 4), (4, 8)):
        for k in range(4):
            a, b = ring[k], ring[(k + 1) % 4]
            faces += [(lo + a, lo + b, hi + b), (lo + a, hi + b, hi + a)]
    faces += [(8 + ring[0], 8 + ring[1], 8 + ring[2]), (8 + ring[0], 8 + ring[2], 8 + ring[3])]  # far face, +z
    return v, faces


def write_stl(path, name, v, faces):
    with open(path, "w") as f:
        f.write(f"solid {name}\n")
        for a, b, c in faces:
            pa, pb, pc = v[a], v[b], v[c]
            u = [pb[i] - pa[i] for i in range(3)]
            w = [pc[i] - pa[i] for i in range(3)]
            n = [u[1] * w[2] - u[2] * w[1], u[2] * w[0] - u[0] * w[2], u[0] * w[1] - u[1] * w[0]]
            norm = sum(x * x for x in n) ** 0.5
            n = [x / norm for x in n]
            f.write(f"  facet normal {n[0]:.6f} {n[1]:.6f} {n[2]:.6f}\n    outer loop\n")
            for p in (pa, pb, pc):
                f.write(f"      vertex {p[0]:.6f} {p[1]:.6f} {p[2]:.6f}\n")
            f.write("    endloop\n  endfacet\n")
        f.write(f"endsolid {name}\n")


if __name__ == "__main__":
    v, faces = chamfered_block(0.09, 0.14, 0.05, 0.01)
    write_stl("gripper_palm.stl", "gripper_palm", v, faces)
