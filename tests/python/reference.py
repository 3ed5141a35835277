"""Independent NumPy references for the binding tests: written from the file formats and the
equations in the C++ headers, sharing no code with the library, so that a test compares two
implementations rather than the binding with itself.

- urdf_*: forward kinematics and collision primitives straight from the URDF XML (xml.etree).
- primitive_sdf / brute_swept_sdf: signed distance to boxes, cylinders and spheres posed along a
  densely sampled linear motion (the definition SweptSdf bounds, by brute force).
- SafetensorsNetwork: the residual MLP of host/include/swept/network.hpp from the raw file, in
  float64.
"""
import json
import struct
import xml.etree.ElementTree as ET

import numpy as np


def _rpy(r, p, y):
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    Rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    Ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    Rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return Rz @ Ry @ Rx


def _origin(elem):
    X = np.eye(4)
    o = elem.find("origin") if elem is not None else None
    if o is not None:
        X[:3, 3] = [float(v) for v in o.get("xyz", "0 0 0").split()]
        X[:3, :3] = _rpy(*[float(v) for v in o.get("rpy", "0 0 0").split()])
    return X


def _axis_rotation(axis, angle):
    a = np.asarray(axis, float) / np.linalg.norm(axis)
    K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K


class Urdf:
    """A serial or tree robot parsed from URDF: links in file order, active joints depth-first."""

    def __init__(self, path):
        root = ET.parse(path).getroot()
        self.links = [l.get("name") for l in root.findall("link")]
        self.joints = {}
        for j in root.findall("joint"):
            axis = j.find("axis")
            self.joints[j.find("child").get("link")] = dict(
                name=j.get("name"), type=j.get("type"), parent=j.find("parent").get("link"),
                origin=_origin(j), axis=[float(v) for v in axis.get("xyz").split()] if axis is not None else [1, 0, 0])
        children = {}
        for child, j in self.joints.items():
            children.setdefault(j["parent"], []).append(child)
        self.root = next(l for l in self.links if l not in self.joints)
        self.active = []
        stack = [self.root]
        self.order = []
        while stack:
            link = stack.pop(0)
            self.order.append(link)
            for c in children.get(link, []):
                if self.joints[c]["type"] != "fixed":
                    self.active.append(self.joints[c]["name"])
                stack.insert(0, c)
        self.collision = []  # (link, X_LG, kind, params)
        for l in root.findall("link"):
            for c in l.findall("collision"):
                g = c.find("geometry")[0]
                if g.tag == "box":
                    params = [float(v) for v in g.get("size").split()]
                elif g.tag == "cylinder":
                    params = [float(g.get("radius")), float(g.get("length"))]
                elif g.tag == "sphere":
                    params = [float(g.get("radius"))]
                else:
                    params = None
                self.collision.append((l.get("name"), _origin(c), g.tag, params))

    def fk(self, q):
        """{link name: X_WL (4, 4)} for configuration q."""
        qi = {name: i for i, name in enumerate(self.active)}
        X = {self.root: np.eye(4)}
        for link in self.order[1:]:
            j = self.joints[link]
            M = np.eye(4)
            if j["type"] in ("revolute", "continuous"):
                M[:3, :3] = _axis_rotation(j["axis"], q[qi[j["name"]]])
            elif j["type"] == "prismatic":
                M[:3, 3] = np.asarray(j["axis"], float) / np.linalg.norm(j["axis"]) * q[qi[j["name"]]]
            X[link] = X[j["parent"]] @ j["origin"] @ M
        return X


def primitive_sdf(kind, params, p):
    """Signed distance of points p (N, 3), given in the shape's frame, to a box, cylinder or sphere."""
    if kind == "sphere":
        return np.linalg.norm(p, axis=1) - params[0]
    if kind == "box":
        d = np.abs(p) - np.asarray(params) / 2
    elif kind == "cylinder":
        d = np.stack([np.linalg.norm(p[:, :2], axis=1) - params[0], np.abs(p[:, 2]) - params[1] / 2], axis=1)
    else:
        raise ValueError(kind)
    return np.linalg.norm(np.maximum(d, 0), axis=1) + np.minimum(d.max(axis=1), 0)


def robot_sdf(urdf, q, points):
    """Signed distance of points (N, 3) in W to the robot's collision primitives at q."""
    X = urdf.fk(q)
    best = np.full(len(points), np.inf)
    for link, X_LG, kind, params in urdf.collision:
        X_WG = X[link] @ X_LG
        p_G = (points - X_WG[:3, 3]) @ X_WG[:3, :3]
        best = np.minimum(best, primitive_sdf(kind, params, p_G))
    return best


def brute_swept_sdf(urdf, q0, q1, points, samples=2001):
    """min over s (sampled) of robot_sdf along the linear motion q0 -> q1."""
    q0, q1 = np.asarray(q0), np.asarray(q1)
    best = np.full(len(points), np.inf)
    for s in np.linspace(0, 1, samples):
        best = np.minimum(best, robot_sdf(urdf, q0 + s * (q1 - q0), points))
    return best


class SafetensorsNetwork:
    """The network file read byte by byte (8-byte header length, JSON header, raw tensors) and
    evaluated in float64 from the equations of network.hpp."""

    def __init__(self, path):
        raw = open(path, "rb").read()
        (n,) = struct.unpack("<Q", raw[:8])
        header = json.loads(raw[8:8 + n])
        self.meta = header.pop("__metadata__", {})
        data = raw[8 + n:]
        self.t = {}
        for name, h in header.items():
            a, b = h["data_offsets"]
            dtype = {"F32": "<f4", "F16": "<f2"}[h["dtype"]]
            self.t[name] = np.frombuffer(data[a:b], dtype=dtype).astype(np.float64).reshape(h["shape"])
        self.blocks = int(self.meta["blocks"])
        self.output_scale = float(self.meta["output_scale"])

    def __call__(self, points, q0, q1):
        """Signed distances (N,) of points (N, 3) for the motion (q0, q1)."""
        points = np.asarray(points, np.float64)
        u = np.concatenate([points, np.broadcast_to(np.concatenate([q0, q1]), (len(points), 2 * len(q0)))], axis=1)
        un = (u - self.t["input_offset"]) * self.t["input_scale"]
        h = un @ self.t["input.weight"].T + self.t["input.bias"]
        for i in range(self.blocks):
            z = np.concatenate([h, un], axis=1) @ self.t[f"blocks.{i}.weight"].T + self.t[f"blocks.{i}.bias"]
            h = h + self.t[f"blocks.{i}.scale"] * np.maximum(z, 0)
        return (h @ self.t["output.weight"].T + self.t["output.bias"])[:, 0] * self.output_scale
