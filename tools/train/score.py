#!/usr/bin/python3
"""Scores a training checkpoint on a dataset's points in PyTorch, fp32: MAE +- std, p99 (mm) and the
per-point classification at a margin (default 5 mm) against the stored distances.

    /usr/bin/python3 tools/train/score.py RUN/best.pt --data TEST_DIR [--split test] [--margin-mm 5]

For a checkpoint whose engines cannot run yet (a variant the C++ side does not take) this is the
score; a shipped model is scored by `swept-bench accuracy` in the engines, which agrees with this to
float rounding (bf16 there: about 0.1 mm). The dataset must carry whatever inputs the checkpoint
takes (swept-label-bound's bound.npy, swept-label-features' features.npy), made with its settings.
"""
import argparse
import json
import os
import sys

import numpy as np
import torch

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from dataset import DatasetError, SweptDataset  # noqa: E402
from export import load_checkpoint  # noqa: E402
from model import OUTPUT_SCALE  # noqa: E402


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("checkpoint", help="best.pt written by train.py")
    ap.add_argument("--data", required=True, help="dataset directory (the paper's distribution: a test set)")
    ap.add_argument("--split", default="test")
    ap.add_argument("--margin-mm", type=float, default=5.0)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--batch", type=int, default=65536)
    args = ap.parse_args(argv)
    torch.set_num_threads(args.threads)
    try:
        model, ckpt = load_checkpoint(args.checkpoint)
    except (OSError, RuntimeError, KeyError) as e:
        raise SystemExit(f"score: {args.checkpoint}: not a checkpoint written by train.py ({e})") from e
    try:
        ds = SweptDataset(args.data, splits=(args.split,), bound=model.bound is not None,
                          features=model.features is not None)
    except DatasetError as e:
        raise SystemExit(f"score: {e}") from e
    if model.bound is not None and ds.bound != {k: model.bound[k] for k in ds.bound}:
        raise SystemExit(f"score: {args.data}'s bound.json has {ds.bound}, the checkpoint takes {model.bound}")
    if model.features is not None and ds.features["spec"] != model.features["spec"]:
        raise SystemExit(f"score: {args.data}'s features.json names other motion features than the checkpoint's")
    if ds.robot_hash != ckpt["dataset"]["robot_hash"]:
        raise SystemExit(f"score: {args.data} is for robot hash {ds.robot_hash}, the checkpoint for "
                         f"{ckpt['dataset']['robot_hash']}")
    if ds.motion_type != ckpt["dataset"]["motion_type"]:
        raise SystemExit(f"score: {args.data} holds {ds.motion_type} motions, the checkpoint was trained on "
                         f"{ckpt['dataset']['motion_type']} ones")
    split = ds.splits[args.split]
    if len(split) == 0:
        raise SystemExit(f"score: {args.data} has no points in split '{args.split}'")
    pred = torch.empty(len(split))
    with torch.no_grad():
        for b in range(0, len(split), args.batch):
            index = torch.arange(b, min(b + args.batch, len(split)))
            pred[b:b + len(index)] = model(split.inputs(index)).float()
    truth = split.distance / OUTPUT_SCALE
    err = (pred - truth).abs().double().numpy()
    free_pred, free_true = pred > args.margin_mm, truth > args.margin_mm
    out = {"checkpoint": os.path.abspath(args.checkpoint), "data": os.path.abspath(args.data), "split": args.split,
           "points": int(len(split)), "mae_mm": float(err.mean()), "std_mm": float(err.std()),
           "p99_mm": float(np.percentile(err, 99)), "margin_mm": args.margin_mm,
           "right": float((free_pred == free_true).double().mean()),
           "false_positive": float((~free_pred & free_true).double().mean()),
           "false_negative": float((free_pred & ~free_true).double().mean())}
    print(f"{args.checkpoint}: MAE {out['mae_mm']:.2f} +- {out['std_mm']:.2f} mm, p99 {out['p99_mm']:.1f} mm over "
          f"{out['points']} points; at {args.margin_mm:g} mm {out['right']:.1%} right, {out['false_positive']:.1%} FP, "
          f"{out['false_negative']:.1%} FN", flush=True)
    print(json.dumps(out))
    return out


if __name__ == "__main__":
    main()
