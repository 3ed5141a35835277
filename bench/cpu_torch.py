#!/usr/bin/python3
"""PyTorch doing CpuEvaluator's work, for `swept-bench cpu`: the same network (tools/train/model.py,
eval mode, BatchNorm in place) over N points x 1 motion, fp32 (Debian's torch on OpenBLAS) and bf16
autocast (oneDNN), same thread count. Prints one JSON line per measurement.

Run with MALLOC_MMAP_THRESHOLD_=2000000000 (the bench sets it): glibc otherwise mmaps and unmaps
every activation over 32 MB and triples a forward pass (see PLATFORM.md).
"""
import argparse
import json
import os
import sys
import time

import torch

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "tools", "train"))
from model import SweptNet  # noqa: E402


def median_time(fn, min_seconds=1.0, min_runs=5):
    for _ in range(2):
        fn()
    times, start, cpu0 = [], time.perf_counter(), time.process_time()
    while len(times) < min_runs or time.perf_counter() - start < min_seconds:
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    cpu = (time.process_time() - cpu0) / len(times)  # all threads of the process
    times.sort()
    return times[len(times) // 2], cpu, len(times)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--points", default="3000,20000")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--blocks", type=int, default=5)
    ap.add_argument("--width", type=int, default=512)
    ap.add_argument("--dof", type=int, default=6)
    ap.add_argument("--seconds", type=float, default=1.0)
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    torch.manual_seed(0)
    model = SweptNet(args.dof, args.blocks, args.width).eval()
    for n in (int(x) for x in args.points.split(",")):
        u = torch.rand(n, 3 + 2 * args.dof)
        u[:, 3:] = u[0, 3:]  # one motion, as CpuEvaluator's run
        for precision in ("fp32", "bf16"):
            def run():
                with torch.no_grad(), torch.autocast("cpu", dtype=torch.bfloat16, enabled=precision == "bf16"):
                    return model(u)
            t, cpu, runs = median_time(run, args.seconds)
            print(json.dumps({"impl": f"torch {precision}", "points": n, "seconds": t, "cpu_seconds": cpu, "runs": runs,
                              "threads": args.threads, "torch": torch.__version__}), flush=True)


if __name__ == "__main__":
    main()
