#!/usr/bin/env python3
"""Writes the collision meshes of kr6r900_mesh (binary STL, metres), the shipped KR6 with every
primitive of kr6r900.urdf replaced by a finely tessellated, edge-rounded closed triangle mesh, as a
CAD export of the same silhouette would give. See ../README.md for what it is for.

Run from this folder: ./make_meshes.py. Deterministic (no randomness); the output is committed.
Each shape is the Minkowski sum of a smaller primitive and a ball of the fillet radius, so it fits
inside the primitive it replaces and keeps its outer dimensions:
  - box: every face a grid (fillet zone and flat zone subdivided separately), mapped onto the
    rounded box by "inner box point + fillet radius x direction"; vertices welded along cube edges;
  - cylinder: a revolved profile (flat cap, quarter-circle rim fillet, side, fillet, cap);
  - sphere: a revolved half circle.
"""
import math
import struct

# Tessellation: angular segments around an axis, segments per quarter fillet, longest flat segment.
AROUND = 48
FILLET_SEGMENTS = 4
FLAT_STEP = 0.015
# Depth of the recessed panels (boxes) and grooves (cylinders) that make every mesh but the sphere
# non-convex, as cast link housings are: a convex mesh would take FCL's convex path, not the BVH one.
RECESS = 0.003


def flat_ticks(lo, hi):
    n = max(1, math.ceil((hi - lo) / FLAT_STEP - 1e-9))
    return [lo + (hi - lo) * i / n for i in range(n)]


def axis_ticks(half, r):
    """Parameters along one cube axis in [-half, half]: fillet zones [-half, -a], [a, half] with
    FILLET_SEGMENTS each (spaced so the mapped angles are even), the flat zone in between."""
    a = half - r
    fillet = [a + r * math.tan(math.pi / 4 * i / FILLET_SEGMENTS) for i in range(FILLET_SEGMENTS + 1)]
    # On the cube face x = half the fillet zone spans 0..45 degrees of the rim: t = a + r tan(angle).
    inner = flat_ticks(-a, a) if a > 0 else []
    return [-v for v in reversed(fillet)] + inner[1:] + fillet if a > 0 else [-v for v in reversed(fillet)] + fillet[1:]


def rounded_box(size, r):
    h = [s / 2 for s in size]
    a = [x - r for x in h]
    ticks = [axis_ticks(h[k], r) for k in range(3)]
    index, verts, faces = {}, [], []

    def vertex(p):
        key = tuple(round(x, 9) for x in p)
        if key not in index:
            c = [max(-a[k], min(a[k], p[k])) for k in range(3)]
            d = [p[k] - c[k] for k in range(3)]
            n = math.sqrt(sum(x * x for x in d))
            q = [c[k] + r * d[k] / n for k in range(3)]
            # Inside the flat zone of a face: sink a smooth panel (zero at the flat zone's edge).
            face = [k for k in range(3) if abs(abs(p[k]) - h[k]) < 1e-12]
            if len(face) == 1:
                f = face[0]
                w = 1.0
                for k in range(3):
                    if k != f:
                        w *= math.cos(math.pi / 2 * min(1.0, abs(p[k]) / a[k])) ** 2
                q[f] -= math.copysign(RECESS * w, p[f])
            index[key] = len(verts)
            verts.append(tuple(q))
        return index[key]

    for axis in range(3):
        for sign in (-1, 1):
            u, v = (axis + 1) % 3, (axis + 2) % 3
            if sign < 0:
                u, v = v, u  # keep (u, v, outward normal) right-handed
            for i in range(len(ticks[u]) - 1):
                for j in range(len(ticks[v]) - 1):
                    def at(ii, jj):
                        p = [0.0, 0.0, 0.0]
                        p[axis] = sign * h[axis]
                        p[u] = ticks[u][ii]
                        p[v] = ticks[v][jj]
                        return vertex(p)
                    q00, q10, q11, q01 = at(i, j), at(i + 1, j), at(i + 1, j + 1), at(i, j + 1)
                    faces += [(q00, q10, q11), (q00, q11, q01)]
    return verts, faces


def revolve(profile):
    """Closed surface of revolution about z from a profile [(rho, z), ...] that starts and ends on
    the axis (rho = 0), walked from the bottom pole to the top pole."""
    verts, faces = [(0.0, 0.0, profile[0][1])], []
    rings = []
    for rho, z in profile[1:-1]:
        rings.append(len(verts))
        for k in range(AROUND):
            t = 2 * math.pi * k / AROUND
            verts.append((rho * math.cos(t), rho * math.sin(t), z))
    top = len(verts)
    verts.append((0.0, 0.0, profile[-1][1]))
    for k in range(AROUND):
        k1 = (k + 1) % AROUND
        faces.append((0, rings[0] + k1, rings[0] + k))
        for lo, hi in zip(rings, rings[1:]):
            faces += [(lo + k, lo + k1, hi + k1), (lo + k, hi + k1, hi + k)]
        faces.append((top, rings[-1] + k, rings[-1] + k1))
    return verts, faces


def arc(cx, cz, r, a0, a1, n):
    return [(cx + r * math.cos(a0 + (a1 - a0) * i / n), cz + r * math.sin(a0 + (a1 - a0) * i / n)) for i in range(n + 1)]


def rounded_cylinder(radius, length, r):
    h = length / 2
    # The side, with a groove of depth RECESS over its middle third.
    side = [(radius - (RECESS if abs(z) < (h - r) / 3 else 0.0), z) for z in flat_ticks(-h + r, h - r)][1:]
    profile = [(0.0, -h)]
    profile += [(rho, -h) for rho in flat_ticks(0, radius - r)][1:]
    profile += arc(radius - r, -h + r, r, -math.pi / 2, 0, FILLET_SEGMENTS)
    profile += side
    profile += arc(radius - r, h - r, r, 0, math.pi / 2, FILLET_SEGMENTS)
    profile += [(rho, h) for rho in reversed(flat_ticks(0, radius - r))][:-1]
    profile.append((0.0, h))
    return revolve(profile)


def sphere(radius):
    return revolve(arc(0, 0, radius, -math.pi / 2, math.pi / 2, AROUND // 2))


def check_closed(verts, faces):
    directed = {}
    for f in faces:
        for k in range(3):
            e = (f[k], f[(k + 1) % 3])
            directed[e] = directed.get(e, 0) + 1
    for (i, j), n in directed.items():
        assert n == 1 and directed.get((j, i)) == 1, f"edge {i}-{j} is not shared by two opposite triangles"
    # Outward orientation: a positive signed volume.
    vol = 0.0
    for a, b, c in faces:
        pa, pb, pc = verts[a], verts[b], verts[c]
        vol += (pa[0] * (pb[1] * pc[2] - pb[2] * pc[1]) - pa[1] * (pb[0] * pc[2] - pb[2] * pc[0]) +
                pa[2] * (pb[0] * pc[1] - pb[1] * pc[0])) / 6
    assert vol > 0, "inward oriented"
    return vol


def write_stl(path, verts, faces):
    with open(path, "wb") as f:
        f.write(b"kr6r900_mesh collision mesh, written by make_meshes.py".ljust(80, b" "))
        f.write(struct.pack("<I", len(faces)))
        for a, b, c in faces:
            pa, pb, pc = verts[a], verts[b], verts[c]
            u = [pb[i] - pa[i] for i in range(3)]
            w = [pc[i] - pa[i] for i in range(3)]
            n = [u[1] * w[2] - u[2] * w[1], u[2] * w[0] - u[0] * w[2], u[0] * w[1] - u[1] * w[0]]
            norm = math.sqrt(sum(x * x for x in n)) or 1.0
            f.write(struct.pack("<12fH", *(x / norm for x in n), *pa, *pb, *pc, 0))


# The primitives of kr6r900.urdf (name: shape, dimensions in m) and the fillet radius of each.
SHAPES = {
    "base_plate": ("box", (0.26, 0.26, 0.08), 0.012),
    "base_a1_housing": ("cylinder", (0.105, 0.12), 0.012),
    "column": ("cylinder", (0.095, 0.16), 0.01),
    "a2_housing": ("cylinder", (0.085, 0.22), 0.012),
    "upper_arm": ("box", (0.40, 0.10, 0.12), 0.015),
    "a2_hub": ("cylinder", (0.075, 0.16), 0.01),
    "a3_hub": ("cylinder", (0.065, 0.14), 0.01),
    "a3_housing": ("box", (0.16, 0.12, 0.13), 0.015),
    "forearm": ("cylinder", (0.05, 0.24), 0.008),
    "forearm_cap": ("sphere", (0.05,), 0),
    "wrist_fork": ("box", (0.08, 0.11, 0.08), 0.01),
    "wrist": ("cylinder", (0.042, 0.09), 0.008),
    "wrist_neck": ("cylinder", (0.036, 0.05), 0.006),
    "flange_disc": ("cylinder", (0.032, 0.01), 0.003),
}

if __name__ == "__main__":
    total = 0
    for name, (kind, dims, fillet) in SHAPES.items():
        if kind == "box":
            v, f = rounded_box(dims, fillet)
        elif kind == "cylinder":
            v, f = rounded_cylinder(dims[0], dims[1], fillet)
        else:
            v, f = sphere(dims[0])
        check_closed(v, f)
        write_stl(f"{name}.stl", v, f)
        total += len(f)
        print(f"{name}.stl: {len(f)} triangles")
    print(f"total: {total} triangles")
