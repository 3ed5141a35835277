"""Reads a swept-gen dataset (manifest.json + shards of .npy arrays) into per-split tensors.

Layout (written by swept-gen):
  DIR/manifest.json  {"format": "swept-dataset", "version": 1, "robot", "robot_hash",
                      "motion_type": "linear"|"spline", "dof", "seed", "sampling": {...},
                      "split": {...}, "motions", "points", "shards": [{"name", "split", "motions", "points"}]}
  DIR/shard-XXXXX/points.npy    float32 (P, 3)  metres
                  distance.npy  float32 (P,)    signed distance, metres, negative inside
                  motion.npy    int32   (P,)    index into this shard's motions.npy
                  motions.npy   float32 (M, 2 dof) q0 then q1, radians
                  motion_id.npy int64   (M,)    global motion index

A split keeps points, distances and a motion index into its own concatenated motion table; a batch
gathers (x, q0, q1) on the fly, so memory is 20 bytes per point instead of 60. Arrays are
copied into memory (a memory map would make every random batch a page fault).
"""
import json
import os
from dataclasses import dataclass

import numpy as np
import torch


class DatasetError(ValueError):
    pass


@dataclass
class Split:
    points: torch.Tensor     # (P, 3) float32, metres
    distance: torch.Tensor   # (P,) float32, metres
    motion: torch.Tensor     # (P,) int64, row of `motions`
    motions: torch.Tensor    # (M, 2 dof) float32, radians
    motion_id: torch.Tensor  # (M,) int64, global motion index
    bound: torch.Tensor = None  # (P,) float32, metres: b = min(LB, clamp) (bound.npy), or None
    features: torch.Tensor = None  # (M, F) float32, metres: per-motion features (features.npy), or None

    def __len__(self) -> int:
        return self.points.shape[0]

    def inputs(self, index: torch.Tensor) -> torch.Tensor:
        """(len(index), 3 + 2 dof) network inputs in SI units: (x, [b], q0, q1, [f]), with b the
        bound and f the motion features when the split has them."""
        columns = [self.points[index]]
        if self.bound is not None:
            columns.append(self.bound[index, None])
        motion = self.motion[index]
        columns.append(self.motions[motion])
        if self.features is not None:
            columns.append(self.features[motion])
        return torch.cat(columns, dim=1)

    def to(self, device) -> "Split":
        return Split(*(t.to(device) for t in (self.points, self.distance, self.motion, self.motions, self.motion_id)),
                     bound=None if self.bound is None else self.bound.to(device),
                     features=None if self.features is None else self.features.to(device))


def _load_array(path: str, dtype, ndim: int, what: str) -> np.ndarray:
    if not os.path.isfile(path):
        raise DatasetError(f"{path}: missing ({what})")
    try:
        a = np.load(path, mmap_mode="r", allow_pickle=False)
    except Exception as e:  # numpy raises ValueError/OSError variants for corrupt files
        raise DatasetError(f"{path}: not a readable .npy file ({e})") from e
    if a.dtype != dtype or a.ndim != ndim:
        raise DatasetError(f"{path}: expected {np.dtype(dtype).name} with {ndim} dimension(s), got {a.dtype.name} {a.shape}")
    return a


def _find_pair(d: dict, pairs):
    for lo, hi in pairs:
        if lo in d and hi in d:
            return np.asarray(d[lo], dtype=np.float64), np.asarray(d[hi], dtype=np.float64)
    return None


class SweptDataset:
    def __init__(self, root: str, splits=("train", "val", "test"), bound: bool = False, features: bool = False):
        """bound: also read each shard's bound.npy (swept-label-bound), whose settings
        DIR/bound.json holds (self.bound). features: also read each shard's features.npy
        (swept-label-features), whose spec DIR/features.json holds (self.features: {"count", "spec"})."""
        self.root = root
        self.bound = None
        self.features = None
        manifest_path = os.path.join(root, "manifest.json")
        try:
            with open(manifest_path) as f:
                self.manifest = json.load(f)
        except (OSError, json.JSONDecodeError) as e:
            raise DatasetError(f"{manifest_path}: cannot read the manifest ({e})") from e
        m = self.manifest
        if m.get("format") != "swept-dataset" or m.get("version") != 1:
            raise DatasetError(f"{manifest_path}: expected format 'swept-dataset' version 1, got "
                               f"{m.get('format')!r} version {m.get('version')!r}")
        for key in ("robot", "robot_hash", "motion_type", "dof", "shards"):
            if key not in m:
                raise DatasetError(f"{manifest_path}: missing key '{key}'")
        self.dof = int(m["dof"])
        self.robot, self.robot_hash, self.motion_type = m["robot"], m["robot_hash"], m["motion_type"]
        if bound:
            b = self._labels_json("bound.json", "swept-bound-labels", "the bound labels' settings", "swept-label-bound")
            self.bound = {k: b[k] for k in ("sphere_cell", "max_step", "chunk", "clamp_m", "base")}
        if features:
            path = os.path.join(root, "features.json")
            j = self._labels_json("features.json", "swept-motion-features", "the motion features' spec",
                                  "swept-label-features")
            if not isinstance(j.get("count"), int) or j["count"] <= 0 or "spec" not in j:
                raise DatasetError(f"{path}: expected a positive feature \"count\" and a \"spec\"")
            self.features = {"count": j["count"], "spec": j["spec"]}
        self.splits = {name: self._load_split(name) for name in splits}

    def _labels_json(self, name: str, fmt: str, what: str, tool: str) -> dict:
        """DIR/name, the settings a labelling tool wrote beside the shards, checked to be its format
        for this dataset's robot."""
        path = os.path.join(self.root, name)
        try:
            with open(path) as f:
                j = json.load(f)
        except (OSError, json.JSONDecodeError) as e:
            raise DatasetError(f"{path}: cannot read {what} ({e}); run {tool} --data {self.root} first") from e
        if j.get("format") != fmt or j.get("robot_hash") != self.robot_hash:
            raise DatasetError(f"{path}: expected {fmt} for robot hash {self.robot_hash}, got "
                               f"{j.get('format')!r} for {j.get('robot_hash')!r}")
        return j

    def _load_split(self, split: str) -> Split:
        shards = [s for s in self.manifest["shards"] if s.get("split") == split]
        points, distance, motion, motions, motion_id, bound, features = [], [], [], [], [], [], []
        motion_base = 0
        for s in shards:
            d = os.path.join(self.root, s["name"])
            p = _load_array(os.path.join(d, "points.npy"), np.float32, 2, "points")
            dist = _load_array(os.path.join(d, "distance.npy"), np.float32, 1, "distance")
            mi = _load_array(os.path.join(d, "motion.npy"), np.int32, 1, "motion index")
            mo = _load_array(os.path.join(d, "motions.npy"), np.float32, 2, "motions")
            gid = _load_array(os.path.join(d, "motion_id.npy"), np.int64, 1, "motion ids")
            n_p, n_m = p.shape[0], mo.shape[0]
            if p.shape[1] != 3 or dist.shape[0] != n_p or mi.shape[0] != n_p:
                raise DatasetError(f"{d}: points {p.shape}, distance {dist.shape}, motion {mi.shape} disagree")
            if mo.shape[1] != 2 * self.dof or gid.shape[0] != n_m:
                raise DatasetError(f"{d}: motions {mo.shape} / motion_id {gid.shape}, expected (M, {2 * self.dof}) / (M,)")
            if s.get("points") is not None and s["points"] != n_p or s.get("motions") is not None and s["motions"] != n_m:
                raise DatasetError(f"{d}: manifest says {s.get('points')} points / {s.get('motions')} motions, "
                                   f"files hold {n_p} / {n_m}")
            if n_p and (mi.min() < 0 or mi.max() >= n_m):
                raise DatasetError(f"{d}: motion.npy indexes outside [0, {n_m})")
            if self.bound is not None:
                b = _load_array(os.path.join(d, "bound.npy"), np.float32, 1, "swept-sphere bound")
                if b.shape[0] != n_p:
                    raise DatasetError(f"{d}: bound.npy holds {b.shape[0]} values for {n_p} points")
                bound.append(torch.from_numpy(np.array(b)))
            if self.features is not None:
                fe = _load_array(os.path.join(d, "features.npy"), np.float32, 2, "motion features")
                if fe.shape != (n_m, self.features["count"]):
                    raise DatasetError(f"{d}: features.npy is {fe.shape}, expected ({n_m}, {self.features['count']})")
                features.append(torch.from_numpy(np.array(fe)))
            points.append(torch.from_numpy(np.array(p)))
            distance.append(torch.from_numpy(np.array(dist)))
            motion.append(torch.from_numpy(mi.astype(np.int64)) + motion_base)
            motions.append(torch.from_numpy(np.array(mo)))
            motion_id.append(torch.from_numpy(np.array(gid)))
            motion_base += n_m
        if not shards:
            empty = torch.zeros(0)
            return Split(empty.reshape(0, 3), empty, empty.long(), empty.reshape(0, 2 * self.dof), empty.long(),
                         bound=None if self.bound is None else empty,
                         features=None if self.features is None else empty.reshape(0, self.features["count"]))
        return Split(torch.cat(points), torch.cat(distance), torch.cat(motion), torch.cat(motions), torch.cat(motion_id),
                     bound=torch.cat(bound) if self.bound is not None else None,
                     features=torch.cat(features) if self.features is not None else None)

    def normalization(self):
        """(offset, scale, source): u_n = (u - offset) * scale maps the sampling box and the joint
        limits to [-1, 1]. Read from the manifest's "sampling" block when it names them; otherwise
        taken from the training split's extent (and `source` says so). swept-gen 0.1 writes the
        box but not the joint limits, so q comes from the training motions' extent, which its
        uniform draw within the sampling limits makes close to those limits."""
        sampling = self.manifest.get("sampling", {}) or {}
        # swept-gen writes box_min_m / box_max_m; the others are accepted for hand-made datasets.
        box = _find_pair(sampling, [("box_min_m", "box_max_m"), ("box_min", "box_max"), ("bounds_min", "bounds_max"),
                                    ("lower", "upper"), ("min", "max")])
        if box is None and isinstance(sampling.get("box"), dict):
            box = _find_pair(sampling["box"], [("min", "max"), ("lower", "upper")])
        limits = _find_pair(sampling, [("joint_lower", "joint_upper"), ("q_min", "q_max"), ("joint_min", "joint_max")])
        if limits is None and isinstance(sampling.get("joint_limits"), dict):
            limits = _find_pair(sampling["joint_limits"], [("lower", "upper"), ("min", "max")])
        train = self.splits.get("train")
        source = []
        if box is None or np.shape(box[0]) != (3,):
            if train is None or len(train) == 0:
                raise DatasetError("no sampling box in the manifest and no training points to take one from")
            box = (train.points.min(0).values.double().numpy(), train.points.max(0).values.double().numpy())
            source.append("x: training points' extent")
        else:
            source.append("x: manifest sampling box")
        if limits is None or np.shape(limits[0]) != (self.dof,):
            if train is None or train.motions.shape[0] == 0:
                raise DatasetError("no joint limits in the manifest and no training motions to take them from")
            q = train.motions.double().reshape(-1, 2, self.dof)
            limits = (q.amin((0, 1)).numpy(), q.amax((0, 1)).numpy())
            source.append("q: training motions' extent")
        else:
            source.append("q: manifest joint limits")
        if self.bound is not None:  # b in [-clamp / 4, clamp] (inside the capsules it is rarely deeper)
            c = float(self.bound["clamp_m"])
            lo = np.concatenate([box[0], [-c / 4], limits[0], limits[0]])
            hi = np.concatenate([box[1], [c], limits[1], limits[1]])
            source.append("b: [-clamp/4, clamp]")
        else:
            lo = np.concatenate([box[0], limits[0], limits[0]])
            hi = np.concatenate([box[1], limits[1], limits[1]])
        if self.features is not None:  # key point positions: the sampling box, per coordinate
            n = self.features["count"] // 3
            lo = np.concatenate([lo, np.tile(box[0], n)])
            hi = np.concatenate([hi, np.tile(box[1], n)])
            source.append("f: the sampling box per coordinate")
        half = np.maximum((hi - lo) / 2, 1e-6)
        offset = (hi + lo) / 2
        return offset.astype(np.float32), (1.0 / half).astype(np.float32), "; ".join(source)


def write_synthetic(root: str, dof: int = 6, motions: int = 30, points_per_motion: int = 200, seed: int = 0,
                    shards_per_split: int = 1):
    """A tiny dataset in swept-gen's format for tests: the 'swept volume' of a motion is a capsule
    between two points that depend smoothly on q0 and q1, so a network can learn something in a
    few steps. Not robot geometry; only the format matters here."""
    rng = np.random.default_rng(seed)
    os.makedirs(root, exist_ok=True)
    split_fraction = {"train": 0.6, "val": 0.25, "test": 0.15}
    counts = {"train": int(motions * 0.6), "val": int(motions * 0.25)}
    counts["test"] = motions - counts["train"] - counts["val"]
    shards, gid = [], 0
    box_min, box_max = np.array([-1.0, -1.0, -0.2]), np.array([1.0, 1.0, 1.4])
    q_lo, q_hi = -np.pi * np.ones(dof), np.pi * np.ones(dof)
    for split in ("train", "val", "test"):
        per_shard = np.array_split(np.arange(counts[split]), shards_per_split)
        for ids in per_shard:
            m = len(ids)
            mo = rng.uniform(np.tile(q_lo, 2), np.tile(q_hi, 2), size=(m, 2 * dof)).astype(np.float32)
            a = np.stack([0.5 * np.cos(mo[:, 0]), 0.5 * np.sin(mo[:, 0]), 0.6 + 0.3 * np.sin(mo[:, 1])], 1)
            b = np.stack([0.5 * np.cos(mo[:, dof]), 0.5 * np.sin(mo[:, dof]), 0.6 + 0.3 * np.sin(mo[:, dof + 1])], 1)
            mi = np.repeat(np.arange(m, dtype=np.int32), points_per_motion)
            p = rng.uniform(box_min, box_max, size=(m * points_per_motion, 3))
            ab = b[mi] - a[mi]
            t = np.clip(((p - a[mi]) * ab).sum(1) / np.maximum((ab * ab).sum(1), 1e-12), 0, 1)
            dist = np.linalg.norm(p - a[mi] - t[:, None] * ab, axis=1) - 0.15
            name = f"shard-{len(shards):05d}"
            d = os.path.join(root, name)
            os.makedirs(d, exist_ok=True)
            np.save(os.path.join(d, "points.npy"), p.astype(np.float32))
            np.save(os.path.join(d, "distance.npy"), dist.astype(np.float32))
            np.save(os.path.join(d, "motion.npy"), mi)
            np.save(os.path.join(d, "motions.npy"), mo)
            np.save(os.path.join(d, "motion_id.npy"), np.arange(gid, gid + m, dtype=np.int64))
            gid += m
            shards.append({"name": name, "split": split, "motions": m, "points": int(m * points_per_motion)})
    manifest = {"format": "swept-dataset", "version": 1, "robot": "synthetic", "robot_hash": "synthetic-0",
                "motion_type": "linear", "dof": dof, "seed": seed,
                "sampling": {"box_min_m": box_min.tolist(), "box_max_m": box_max.tolist(),
                             "joint_lower": q_lo.tolist(), "joint_upper": q_hi.tolist(),
                             "points_per_motion": points_per_motion},
                "split": split_fraction, "motions": motions, "points": int(sum(s["points"] for s in shards)),
                "shards": shards}
    with open(os.path.join(root, "manifest.json"), "w") as f:
        json.dump(manifest, f, indent=1)
    return root


def add_synthetic_bound(root: str, clamp: float = 0.5, slack: float = 0.03, base: bool = True) -> dict:
    """bound.npy and bound.json for a synthetic dataset, as swept-label-bound writes them for a real
    one: b = min(d - slack, clamp) is a lower bound of every stored distance d (a real bound comes
    from the robot's sphere cover; only the format and the training path matter here)."""
    with open(os.path.join(root, "manifest.json")) as f:
        m = json.load(f)
    for s in m["shards"]:
        d = np.load(os.path.join(root, s["name"], "distance.npy"))
        np.save(os.path.join(root, s["name"], "bound.npy"), np.minimum(d - slack, clamp).astype(np.float32))
    settings = {"sphere_cell": 0.07, "max_step": 0.1, "chunk": 8, "clamp_m": clamp, "base": base}
    with open(os.path.join(root, "bound.json"), "w") as f:
        json.dump(dict(settings, format="swept-bound-labels", version=1, robot_hash=m["robot_hash"]), f)
    return settings


def add_synthetic_features(root: str) -> dict:
    """features.npy and features.json for a synthetic dataset, as swept-label-features writes them
    for a real one: the two ends of write_synthetic's capsule (the "key point" of one link at s = 0
    and s = 1), so that the features carry what the distance depends on."""
    with open(os.path.join(root, "manifest.json")) as f:
        m = json.load(f)
    dof = int(m["dof"])
    for s in m["shards"]:
        mo = np.load(os.path.join(root, s["name"], "motions.npy")).astype(np.float64)
        ends = [np.stack([0.5 * np.cos(mo[:, o]), 0.5 * np.sin(mo[:, o]), 0.6 + 0.3 * np.sin(mo[:, o + 1])], 1)
                for o in (0, dof)]
        np.save(os.path.join(root, s["name"], "features.npy"), np.concatenate(ends, 1).astype(np.float32))
    spec = {"kind": "link_key_points", "s": [0.0, 1.0], "points": [{"link": "synthetic", "p_L": [0.0, 0.0, 0.0]}]}
    j = {"format": "swept-motion-features", "version": 1, "robot_hash": m["robot_hash"], "count": 6, "spec": spec}
    with open(os.path.join(root, "features.json"), "w") as f:
        json.dump(j, f)
    return j
