#!/usr/bin/python3
"""Exports a trained SweptNet to the safetensors file that swept::Network::load reads.

BatchNorm fold (swept/network.hpp). In eval mode block i computes, with z = cat[h, u_n],
    h_i = h_{i-1} + a .* ReLU(W z + b) + t,    a = gamma / sqrt(var + eps),  t = beta - mean .* a.
Since a .* ReLU(y) = sign(a) .* ReLU(|a| .* y):
  - |a| goes into the rows of W and b  (W' = |a| W, b' = |a| b),
  - sign(a) becomes the block's scale s (+-1; +1 where a = 0, whose rows are then zero anyway),
  - the shift t is not applied in the block. It only ever adds to h along the skip path, so the
    true h equals the exported h plus T_i = t_1 + ... + t_i. Every later consumer of h gets T
    folded into its bias: block j's pre-activation W_h (h + T) + ... gains W_h T_{j-1} in b
    (before the |a| scaling), and the output layer gains w_out . T_B in its bias.
The fold is done in float64 and rounded once at the end; test_export.py checks that it changes the
output by less than 1e-5 mm.

safetensors is written by hand (json + struct): Debian has no safetensors package, and the format
is an 8-byte little-endian header length, a JSON header and raw little-endian tensors.
"""
import argparse
import json
import os
import struct
import sys

import numpy as np
import torch

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from model import OUTPUT_SCALE, OUTPUT_UNIT, SweptNet  # noqa: E402

FORMAT, FORMAT_VERSION, FORMAT_VERSION_BOUND = "swept-net", "1", "2"
_DTYPES = {"F32": np.dtype("<f4"), "F16": np.dtype("<f2"), "F64": np.dtype("<f8")}


def fold(model: SweptNet) -> dict:
    """The inference tensors of network.hpp (float64 numpy arrays) from a model's eval-mode parameters."""
    n, in_dim = model.n_dim, model.in_dim
    d = lambda t: t.detach().double().cpu().numpy()  # noqa: E731
    tensors = {"input_offset": d(model.input_offset), "input_scale": d(model.input_scale),
               "input.weight": d(model.input.weight), "input.bias": d(model.input.bias)}
    shift = np.zeros(n)  # T: what the exported h lacks compared with the true h
    for i, block in enumerate(model.blocks):
        W, b = d(block.linear.weight), d(block.linear.bias)
        bn = block.bn
        a = d(bn.weight) / np.sqrt(d(bn.running_var) + bn.eps)
        t = d(bn.bias) - d(bn.running_mean) * a
        b = b + W[:, :n] @ shift
        magnitude = np.abs(a)
        tensors[f"blocks.{i}.weight"] = magnitude[:, None] * W
        tensors[f"blocks.{i}.bias"] = magnitude * b
        tensors[f"blocks.{i}.scale"] = np.where(a < 0, -1.0, 1.0)
        shift = shift + t
    w_out, b_out = d(model.output.weight), d(model.output.bias)
    tensors["output.weight"] = w_out.reshape(1, n)
    tensors["output.bias"] = (b_out + w_out @ shift).reshape(1)
    assert tensors["input.weight"].shape == (n, in_dim)
    return tensors


def folded_forward(tensors: dict, u: np.ndarray, base: bool = False) -> np.ndarray:
    """network.hpp's equations in float64 (what evaluateReference computes): (P, in_dim) SI -> (P,) output units."""
    u = np.asarray(u, dtype=np.float64)
    u_n = (u - tensors["input_offset"]) * tensors["input_scale"]
    h = u_n @ tensors["input.weight"].T + tensors["input.bias"]
    i = 0
    while f"blocks.{i}.weight" in tensors:
        z = np.concatenate([h, u_n], axis=1)
        a = z @ tensors[f"blocks.{i}.weight"].T + tensors[f"blocks.{i}.bias"]
        h = h + tensors[f"blocks.{i}.scale"] * np.maximum(a, 0.0)
        i += 1
    out = h @ tensors["output.weight"][0] + tensors["output.bias"][0]
    return out + (u[:, 3] / OUTPUT_SCALE if base else 0.0)


def unfold(path: str) -> SweptNet:
    """A SweptNet whose eval-mode function is the folded model file's (fold's inverse up to the
    fold's freedom): each block's weights are the file's, its BatchNorm the identity statistics
    (mean 0, var 1 - eps) with the block's +-1 scale as gamma and beta 0. Used to fine-tune a
    shipped file, whose checkpoint is not kept (train.py --init)."""
    tensors, _, meta = read_safetensors(path)
    if meta.get("format") != FORMAT:
        raise ValueError(f"{path}: not a {FORMAT} file (format {meta.get('format')!r})")
    bound = json.loads(meta["bound_input"]) if "bound_input" in meta else None
    n_b, n_dim, dof = int(meta["blocks"]), int(meta["width"]), int(meta["dof"])
    model = SweptNet(dof, n_b, n_dim, tensors["input_offset"], tensors["input_scale"], bound=bound)
    t = lambda a: torch.from_numpy(np.ascontiguousarray(a)).float()  # noqa: E731
    with torch.no_grad():
        model.input.weight.copy_(t(tensors["input.weight"]))
        model.input.bias.copy_(t(tensors["input.bias"]))
        for i, block in enumerate(model.blocks):
            block.linear.weight.copy_(t(tensors[f"blocks.{i}.weight"]))
            block.linear.bias.copy_(t(tensors[f"blocks.{i}.bias"]))
            block.bn.running_mean.zero_()
            block.bn.running_var.fill_(1.0 - block.bn.eps)
            block.bn.weight.copy_(t(tensors[f"blocks.{i}.scale"]))
            block.bn.bias.zero_()
        model.output.weight.copy_(t(tensors["output.weight"]))
        model.output.bias.copy_(t(tensors["output.bias"]))
    return model.eval()


def _json_safe(value):
    """The training record with NaN and infinities as null (not measured): they are not JSON, and
    the C++ loader refuses a record that does not parse."""
    if isinstance(value, float) and not np.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_safe(v) for v in value]
    return value


def metadata_for(model: SweptNet, robot: str, robot_hash: str, motion_type: str, training: dict) -> dict:
    dof = model.dof
    meta = {"format": FORMAT, "format_version": FORMAT_VERSION_BOUND if model.bound else FORMAT_VERSION,
            "robot": robot, "robot_hash": robot_hash,
            "motion_type": motion_type, "dof": str(dof), "blocks": str(model.n_b), "width": str(model.n_dim),
            "input_layout": f"x,y,z,{'b,' if model.bound else ''}q0[{dof}],q1[{dof}]", "output_unit": OUTPUT_UNIT,
            "output_scale": repr(OUTPUT_SCALE), "training": json.dumps(_json_safe(training), sort_keys=True, allow_nan=False)}
    if model.bound:  # the keys and order of BoundInput::json (network.hpp)
        b = model.bound
        meta["bound_input"] = json.dumps({"sphere_cell": float(b["sphere_cell"]), "max_step": float(b["max_step"]),
                                          "chunk": int(b["chunk"]), "clamp_m": float(b["clamp_m"]),
                                          "base": bool(b["base"])})
    return meta


def write_safetensors(path: str, tensors: dict, metadata: dict, dtypes: dict) -> None:
    """tensors: name -> array; dtypes: name -> 'F32' | 'F16' | 'F64'. Raises ValueError on overflow."""
    header, blobs, offset = {"__metadata__": metadata}, [], 0
    for name, array in tensors.items():
        dtype = dtypes[name]
        a = np.ascontiguousarray(np.asarray(array, dtype=np.float64))
        converted = a.astype(_DTYPES[dtype])
        if not np.all(np.isfinite(converted)):
            raise ValueError(f"{path}: tensor {name} is not finite in {dtype} (max |value| {np.abs(a).max():g})")
        blob = converted.tobytes()
        header[name] = {"dtype": dtype, "shape": list(a.shape), "data_offsets": [offset, offset + len(blob)]}
        blobs.append(blob)
        offset += len(blob)
    text = json.dumps(header, separators=(",", ":")).encode()
    text += b" " * ((8 - (8 + len(text)) % 8) % 8)  # data section 8-byte aligned, as safetensors writers do
    with open(path, "wb") as f:
        f.write(struct.pack("<Q", len(text)))
        f.write(text)
        for blob in blobs:
            f.write(blob)


def read_safetensors(path: str):
    """(tensors as float64 arrays, dtypes, metadata): the reader tests use."""
    with open(path, "rb") as f:
        raw = f.read()
    (n,) = struct.unpack("<Q", raw[:8])
    header = json.loads(raw[8:8 + n])
    metadata = header.pop("__metadata__", {})
    data = raw[8 + n:]
    tensors, dtypes = {}, {}
    for name, e in header.items():
        b, end = e["data_offsets"]
        tensors[name] = np.frombuffer(data[b:end], dtype=_DTYPES[e["dtype"]]).reshape(e["shape"]).astype(np.float64)
        dtypes[name] = e["dtype"]
    return tensors, dtypes, metadata


def export(model: SweptNet, path: str, robot: str, robot_hash: str, motion_type: str, training: dict,
           fp16: bool = False) -> dict:
    """Writes the folded model; a 16-bit variant stores every weight as F16 and keeps the
    normalization F32 (as Network::save does). Returns the folded float64 tensors."""
    if model.features:
        # No file format names motion features yet: swept/network.hpp would need a version that
        # says which, and CpuEvaluator and VkEngine would compute them per motion. The variant did
        # not beat the bound alone (tools/train/README.md), so it was not carried into the engines.
        raise ValueError("export: a network that takes motion features cannot be exported; the engines do not "
                         "compute them (train with --no-export and score with tools/train/score.py)")
    tensors = fold(model)
    dtypes = {name: ("F16" if fp16 and not name.startswith("input_") else "F32") for name in tensors}
    write_safetensors(path, tensors, metadata_for(model, robot, robot_hash, motion_type, training), dtypes)
    return tensors


def write_golden(model: SweptNet, path: str, points: np.ndarray, motions: np.ndarray, model_file: str,
                 bound: np.ndarray = None) -> None:
    """Golden inputs and outputs for the C++ parity test: every point against every motion, the
    reference computed by PyTorch itself (the unfolded eval-mode model, in float64). A model with
    a bound input takes `bound` [k][i] (metres), which the file then holds too."""
    points = np.asarray(points, dtype=np.float32)
    motions = np.asarray(motions, dtype=np.float32)
    if model.bound is not None and (bound is None or np.shape(bound) != (len(motions), len(points))):
        raise ValueError("write_golden: a model with a bound input needs bound[k][i] for every motion and point")
    m = model.to(torch.float64).eval()
    with torch.no_grad():
        rows = []
        for k, q in enumerate(motions):
            cols = [torch.from_numpy(points).double()]
            if model.bound is not None:
                cols.append(torch.from_numpy(np.asarray(bound[k], dtype=np.float32)).double()[:, None])
            cols.append(torch.from_numpy(q).double().expand(len(points), -1))
            rows.append((m(torch.cat(cols, 1)) * OUTPUT_SCALE).numpy())
    model.to(torch.float32)
    golden = {"model": os.path.basename(model_file), "unit": "m", "layout": "distance[k][i]: motion k, point i",
              "points": points.astype(np.float64).tolist(), "motions": motions.astype(np.float64).tolist(),
              "distance": [r.tolist() for r in rows]}
    if model.bound is not None:
        golden["bound"] = np.asarray(bound, dtype=np.float32).astype(np.float64).tolist()
    with open(path, "w") as f:
        json.dump(golden, f)


def load_checkpoint(path: str) -> tuple:
    ckpt = torch.load(path, map_location="cpu")
    arch = ckpt["architecture"]
    model = SweptNet(arch["dof"], arch["n_b"], arch["n_dim"], bound=arch.get("bound"), features=arch.get("features"))
    model.load_state_dict(ckpt["model"])
    model.eval()
    return model, ckpt


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("checkpoint", help="best.pt written by train.py")
    ap.add_argument("--out", required=True, help="output .safetensors path")
    ap.add_argument("--fp16", action="store_true", help="write the 16-bit variant (F16 weights)")
    ap.add_argument("--first-loop-slack", type=float,
                    help="metres: record the GccOptions::first_loop_slack this network was tuned for (training "
                         "record key first_loop_slack_m; sweptd and swept-bench use it unless told another)")
    args = ap.parse_args(argv)
    model, ckpt = load_checkpoint(args.checkpoint)
    ds = ckpt["dataset"]
    training = dict(ckpt.get("training", {}))
    if args.first_loop_slack is not None:
        if not 0 <= args.first_loop_slack <= 1:
            raise SystemExit(f"export: --first-loop-slack expected a value in [0, 1] m, got {args.first_loop_slack}")
        training["first_loop_slack_m"] = args.first_loop_slack
    export(model, args.out, ds["robot"], ds["robot_hash"], ds["motion_type"], training, args.fp16)
    print(f"export: wrote {args.out} ({'F16' if args.fp16 else 'F32'} weights)")


if __name__ == "__main__":
    main()
