#!/usr/bin/python3
"""Trains the paper's network on a swept-gen dataset (section VI's recipe by default).

    /usr/bin/python3 tools/train/train.py --data DATA_DIR --out RUN_DIR [--blocks 5 --width 512]

Recipe: Adam (lr 1e-3, betas 0.9/0.999), ReduceLROnPlateau on the validation loss (factor 0.1,
patience 10), 200 epochs, the checkpoint with the best validation loss kept (RUN_DIR/best.pt) and
evaluated on the test split: MAE mean, std and 99th percentile in mm (RUN_DIR/results.json).

Loss: L1 (mean absolute error) on the signed distance in mm. The paper reports MAE and selects by
validation loss, so L1 makes the training objective, the selection criterion and the reported
metric the same quantity. It is also robust to the long tail of far-away points, whose absolute
errors MSE would square and let dominate the near-surface points that decide collisions.

Precision: bf16 autocast where the hardware has fast bf16 (CUDA with bf16, or a CPU with
AVX512_BF16), fp32 otherwise; --precision forces one. Weights, optimizer state, BatchNorm
statistics and the loss stay fp32 (autocast only lowers the matmuls). The test split is always
evaluated in fp32, the precision the exported model runs in.

Writes RUN_DIR/log.csv (one row per epoch), RUN_DIR/loss.png, best.pt, results.json and, unless
--no-export, model.safetensors, model-fp16.safetensors and golden.json (see export.py).

Data-parallel: started by torchrun (`torchrun --standalone --nproc_per_node N tools/train/train.py ...`),
every process takes 1/N of each global batch of --batch points (the same permutation everywhere, so
the global batches are those of a single process), and DistributedDataParallel averages the
gradients: gloo on CPU, NCCL on CUDA (one GPU per process). Rank 0 alone validates, checkpoints,
logs and exports, and broadcasts what every rank must agree on (validation loss, stop). On CUDA the
BatchNorm layers become SyncBatchNorm, so N GPUs compute what one would; on CPU (gloo has no
SyncBatchNorm) each process normalizes its own share of the batch, which makes the result differ
slightly from a single process (test_train.py states the tolerance it checks).
"""
import argparse
import csv
import json
import math
import os
import sys
import time

import numpy as np
import torch

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import export as exporter  # noqa: E402
from dataset import SweptDataset  # noqa: E402
from model import OUTPUT_SCALE, SweptNet  # noqa: E402


def cpu_has_avx512_bf16() -> bool:
    try:
        with open("/proc/cpuinfo") as f:
            return any("avx512_bf16" in line.split() for line in f if line.startswith("flags"))
    except OSError:
        return False


def choose_precision(requested: str, device: torch.device) -> str:
    if requested != "auto":
        return requested
    if device.type == "cuda":
        return "bf16" if torch.cuda.is_bf16_supported() else "fp16"
    return "bf16" if cpu_has_avx512_bf16() else "fp32"


def autocast(device: torch.device, precision: str):
    if precision == "fp32":
        return torch.autocast(device.type, enabled=False)
    dtype = torch.bfloat16 if precision == "bf16" else torch.float16
    return torch.autocast(device.type, dtype=dtype)


def fmt_seconds(s: float) -> str:
    s = int(max(s, 0))
    return f"{s // 3600}h{s % 3600 // 60:02d}m{s % 60:02d}s" if s >= 3600 else f"{s // 60}m{s % 60:02d}s"


class Distributed:
    """World size, rank and the collective calls the training loop needs; a no-op for one process."""

    def __init__(self, device_arg: str):
        self.world = int(os.environ.get("WORLD_SIZE", "1"))
        self.rank = int(os.environ.get("RANK", "0"))
        self.local_rank = int(os.environ.get("LOCAL_RANK", "0"))
        cuda = torch.cuda.is_available() and device_arg in ("auto", "cuda")
        if self.world > 1:
            import torch.distributed as dist
            self.dist = dist
            dist.init_process_group(backend="nccl" if cuda else "gloo")
            if cuda:
                torch.cuda.set_device(self.local_rank)
        self.device = torch.device(f"cuda:{self.local_rank}" if cuda and self.world > 1 else
                                   ("cuda" if cuda else "cpu") if device_arg == "auto" else device_arg)

    @property
    def main(self) -> bool:
        return self.rank == 0

    def broadcast(self, value: float) -> float:
        """Rank 0's value on every rank."""
        if self.world == 1:
            return value
        t = torch.tensor([value], dtype=torch.float64, device=self.device)
        self.dist.broadcast(t, 0)
        return float(t.item())

    def wrap(self, model):
        if self.world == 1:
            return model
        if self.device.type == "cuda":
            model = torch.nn.SyncBatchNorm.convert_sync_batchnorm(model)
        return torch.nn.parallel.DistributedDataParallel(
            model, device_ids=[self.local_rank] if self.device.type == "cuda" else None)

    def close(self):
        """Ends a rank's part; with several processes the process ends here (os._exit), once every
        rank has reached this point. PyTorch 1.13's gloo process group can deadlock in its
        destructor (the main thread joins a worker thread, holding the GIL, while the worker frees a
        tensor and waits for the GIL: seen here as a rank spinning after training, the suite's
        train_distributed test then timing out), and nothing is left to clean up: every file is
        written and closed by then."""
        if self.world > 1:
            self.dist.barrier()
            sys.stdout.flush()
            sys.stderr.flush()
            os._exit(0)


def signed_errors(model, split, device, precision, batch, max_points=None):
    """(prediction - target, target) in mm over a split (or its first max_points points), eval mode."""
    model.eval()
    n = len(split) if max_points is None else min(len(split), max_points)
    errors, targets = torch.empty(n, dtype=torch.float32), torch.empty(n, dtype=torch.float32)
    with torch.no_grad(), autocast(device, precision):
        for b in range(0, n, batch):
            index = torch.arange(b, min(b + batch, n), device=split.points.device)
            pred = model(split.inputs(index)).float()
            target = split.distance[index] / OUTPUT_SCALE
            errors[b:b + len(index)] = (pred - target).cpu()
            targets[b:b + len(index)] = target.cpu()
    return errors, targets


def evaluate(model, split, device, precision, batch, max_points=None):
    """Absolute errors in mm over a split (or its first max_points points), eval mode."""
    return signed_errors(model, split, device, precision, batch, max_points)[0].abs()


def weighted_l1(error, target, near_weight, near_band_mm, over_weight):
    """The training loss (mm): L1, where a point with |target| < near_band_mm weighs near_weight
    and, among those, a prediction above its target weighs over_weight times one below it.

    over_weight > 1 makes the near-surface part a pinball (quantile) loss: its minimizer is the
    1 / (1 + over_weight) quantile of the target given the input, not the median, so the network
    predicts low where it is unsure. A clearance is a minimum over points, and a prediction above
    the truth near the surface is what turns a collision into a predicted "free" (a false
    negative); one below it only costs an exact check. The normalization (by the near weights,
    not by the signed ones) keeps it a proper pinball loss."""
    near = target.abs() < near_band_mm
    w = torch.where(near, near_weight, 1.0)
    over = torch.where(near & (error > 0), over_weight, 1.0)
    return (error.abs() * w * over).sum() / w.sum()


def init_from(model: SweptNet, path: str, robot_hash: str, motion_type: str) -> bool:
    """Loads the weights of `path` (a train.py checkpoint, or a model file it or Network::save
    wrote) into `model`, whose architecture, inputs, robot and motion type must be the file's.
    Returns whether the BatchNorms must stay frozen: a model file holds them folded (export.py), so
    they come back as the identity statistics with the +-1 scales of the fold, and batch statistics
    would change the function that was trained; their scale and shift still learn. A checkpoint of
    such a fine-tune says so (frozen_batchnorm) and stays frozen too."""
    if path.endswith(".pt"):
        source, ckpt = exporter.load_checkpoint(path)
        source_hash = ckpt.get("dataset", {}).get("robot_hash")
        source_type = ckpt.get("dataset", {}).get("motion_type")
        frozen = bool(ckpt.get("frozen_batchnorm", False))
    else:
        source = exporter.unfold(path)
        meta = exporter.read_safetensors(path)[2]
        source_hash, source_type = meta.get("robot_hash"), meta.get("motion_type")
        frozen = True
    if source.architecture() != model.architecture():
        raise SystemExit(f"train: --init {path} is a {source.architecture()} network; this run builds "
                         f"{model.architecture()} (--blocks, --width, --bound and the dataset's bound.json must match)")
    if source_hash != robot_hash:
        raise SystemExit(f"train: --init {path} was trained for robot hash {source_hash}, the dataset is of {robot_hash}")
    if source_type != motion_type:
        raise SystemExit(f"train: --init {path} was trained on {source_type} motions, the dataset holds {motion_type}")
    model.load_state_dict(source.state_dict())
    return frozen


def set_train(net, frozen_bn: bool):
    """Training mode, except for frozen BatchNorms (see init_from), which keep their statistics.
    _BatchNorm covers the SyncBatchNorm that Distributed.wrap makes of them on CUDA."""
    net.train()
    if frozen_bn:
        for m in net.modules():
            if isinstance(m, torch.nn.modules.batchnorm._BatchNorm):
                m.eval()


def plot(log_rows, path, loss_name="L1"):
    try:
        import matplotlib
    except ImportError:  # the GPU machine's python may lack it; the CSV log has the same data
        print(f"plot: matplotlib missing, {path} not written", flush=True)
        return
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    epochs = [r["epoch"] for r in log_rows]
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.plot(epochs, [r["train_loss_mm"] for r in log_rows], label=f"train {loss_name} (mm)")
    ax.plot(epochs, [r["val_loss_mm"] for r in log_rows], label=f"validation {loss_name} (mm)")
    ax.set_xlabel("epoch")
    ax.set_ylabel("mean absolute error (mm)" if loss_name == "L1" else "loss (mm)")
    ax.set_yscale("log")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def main(argv=None):
    ap = argparse.ArgumentParser(description="Train the swept-volume SDF network (paper section VI).")
    ap.add_argument("--data", required=True, help="dataset directory (manifest.json + shards)")
    ap.add_argument("--out", required=True, help="run directory for checkpoints, log and exports")
    ap.add_argument("--blocks", type=int, default=5, help="n_b (paper: 5 or 11)")
    ap.add_argument("--width", type=int, default=512, help="n_dim (paper: 512 or 1024)")
    ap.add_argument("--epochs", type=int, default=200)
    ap.add_argument("--batch", type=int, default=4096, help="training batch (points)")
    ap.add_argument("--lr", type=float, default=1e-3)
    ap.add_argument("--patience", type=int, default=10)
    ap.add_argument("--precision", choices=["auto", "fp32", "bf16", "fp16"], default="auto")
    ap.add_argument("--device", default="auto", help="auto | cpu | cuda")
    ap.add_argument("--threads", type=int, default=2, help="CPU threads (torch.set_num_threads)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--steps-per-epoch", type=int, default=0, help="cap on steps per epoch (0: the whole split)")
    ap.add_argument("--val-points", type=int, default=0, help="cap on validation points per epoch (0: all)")
    ap.add_argument("--max-minutes", type=float, default=0,
                    help="time budget: start no epoch that would end past it (0: none)")
    ap.add_argument("--finish", action="store_true",
                    help="train no more: evaluate, plot and export the best checkpoint and log.csv already in --out "
                         "(for a run that was stopped; give the run's own flags, which the record repeats)")
    ap.add_argument("--no-export", action="store_true")
    ap.add_argument("--bound", action="store_true",
                    help="the network takes the swept-sphere bound b as an input and corrects it (issue 12): the "
                         "dataset must carry swept-label-bound's bound.npy; see model.py")
    ap.add_argument("--bound-feature-only", action="store_true",
                    help="with --bound: b is an input only, the output is not b plus a correction")
    ap.add_argument("--motion-features", action="store_true",
                    help="the network also takes per-motion features (link key points, swept/motion_features.hpp): the "
                         "dataset must carry swept-label-features' features.npy; see model.py")
    ap.add_argument("--near-weight", type=float, default=1.0,
                    help="loss weight of points with |d| < --near-band relative to the others (1: plain L1)")
    ap.add_argument("--near-band", type=float, default=0.1, help="metres; see --near-weight and --over-weight")
    ap.add_argument("--over-weight", type=float, default=1.0,
                    help="within --near-band, weight of a prediction above its target relative to one below it (1: L1; "
                         "> 1: a quantile loss that predicts low near the surface, see weighted_l1); the validation "
                         "loss that selects the checkpoint is then the same loss")
    ap.add_argument("--init", help="start from these weights (a best.pt or a .safetensors model file of the same "
                                   "architecture and inputs) instead of random ones: fine-tuning")
    args = ap.parse_args(argv)
    if args.motion_features and not args.no_export:
        raise SystemExit("train: --motion-features needs --no-export: no engine computes motion features, so the "
                         "model cannot be exported (score it with tools/train/score.py)")

    torch.set_num_threads(args.threads)
    torch.manual_seed(args.seed)
    np.random.seed(args.seed)
    ddp = Distributed(args.device)
    device = ddp.device
    precision = choose_precision(args.precision, device)
    if args.batch % ddp.world:
        raise SystemExit(f"train: --batch {args.batch} must be a multiple of the {ddp.world} processes")
    if args.finish and ddp.world > 1:
        raise SystemExit("train: --finish runs in one process, not under torchrun")
    log = print if ddp.main else (lambda *a, **k: None)
    os.makedirs(args.out, exist_ok=True)

    t_load = time.time()
    ds = SweptDataset(args.data, bound=args.bound, features=args.motion_features)
    if args.bound and args.bound_feature_only:
        ds.bound["base"] = False
    offset, scale, norm_source = ds.normalization()
    train, val, test = (ds.splits[s].to(device) for s in ("train", "val", "test"))
    if len(train) < 2 or len(val) == 0 or len(test) == 0:
        raise SystemExit(f"train: dataset {args.data} needs train, val and test points "
                         f"(has {len(train)}, {len(val)}, {len(test)})")
    log(f"data: {len(train)} train / {len(val)} val / {len(test)} test points, robot {ds.robot}, "
          f"{ds.motion_type}, loaded in {time.time() - t_load:.1f} s; normalization from {norm_source}", flush=True)

    model = SweptNet(ds.dof, args.blocks, args.width, offset, scale, bound=ds.bound, features=ds.features)
    frozen_bn = False
    if args.init:
        frozen_bn = init_from(model, args.init, ds.robot_hash, ds.motion_type)
        log(f"init: weights of {args.init}{' (BatchNorms frozen: a folded model file)' if frozen_bn else ''}", flush=True)
    else:
        # Start the output at the median training distance (or, correcting the bound, at the median
        # correction): distances are hundreds of mm, and with Adam's ~lr-sized steps a zero-mean
        # start spends thousands of steps only learning that offset.
        with torch.no_grad():
            start = train.distance - train.bound if model.base else train.distance
            model.output.bias.fill_(float(start.median()) / OUTPUT_SCALE)
    model = model.to(device)
    # Every rank seeded the same, so every rank starts from the same weights (DDP also broadcasts
    # rank 0's at wrap time); `net` is what trains, `model` the plain module we evaluate and save.
    net = ddp.wrap(model)
    if ddp.world > 1:
        model = net.module  # on CUDA its BatchNorms are now SyncBatchNorms, with the same state keys
    optimizer = torch.optim.Adam(net.parameters(), lr=args.lr, betas=(0.9, 0.999))
    scheduler = torch.optim.lr_scheduler.ReduceLROnPlateau(optimizer, mode="min", factor=0.1, patience=args.patience)
    scaler = torch.cuda.amp.GradScaler(enabled=(precision == "fp16" and device.type == "cuda"))
    if not args.near_band > 0 or not math.isfinite(args.near_band):
        raise SystemExit(f"train: --near-band must be a finite number of metres > 0, got {args.near_band}")
    for name in ("near_weight", "over_weight"):
        if not getattr(args, name) > 0 or not math.isfinite(getattr(args, name)):
            raise SystemExit(f"train: --{name.replace('_', '-')} must be a finite number > 0, got {getattr(args, name)}")

    def loss_fn(pred, target):
        if args.near_weight == 1.0 and args.over_weight == 1.0:
            return (pred - target).abs().mean()
        return weighted_l1(pred - target, target, args.near_weight, args.near_band / OUTPUT_SCALE, args.over_weight)

    def validation_loss():
        if args.over_weight == 1.0:  # the MAE, as the paper selects
            return evaluate(model, val, device, precision, max(batch, 8192), val_points).mean().item()
        error, target = signed_errors(model, val, device, precision, max(batch, 8192), val_points)
        return weighted_l1(error, target, args.near_weight, args.near_band / OUTPUT_SCALE, args.over_weight).item()
    log(f"model: {args.blocks}x{args.width}, {sum(p.numel() for p in model.parameters())} parameters, "
        f"{device.type} {precision}, {args.threads} threads, batch {args.batch}"
        f"{f' over {ddp.world} processes' if ddp.world > 1 else ''}", flush=True)

    steps = len(train) // args.batch if len(train) >= args.batch else 1
    batch = min(args.batch, len(train))
    batch -= batch % ddp.world  # each rank takes an equal share
    if args.steps_per_epoch:
        steps = min(steps, args.steps_per_epoch)
    val_points = args.val_points or None
    generator = torch.Generator(device="cpu").manual_seed(args.seed)

    log_rows, best_val, best_epoch = [], math.inf, -1
    ckpt_path = os.path.join(args.out, "best.pt")
    dataset_record = {"path": os.path.abspath(args.data), "robot": ds.robot, "robot_hash": ds.robot_hash,
                      "motion_type": ds.motion_type, "seed": ds.manifest.get("seed"),
                      "motions": ds.manifest.get("motions"), "points": ds.manifest.get("points"),
                      "normalization": norm_source}
    t_start = time.time()
    last_print = t_start
    if args.finish:
        with open(os.path.join(args.out, "log.csv")) as f:
            log_rows = [{k: float(v) for k, v in row.items()} for row in csv.DictReader(f)]
        for row in log_rows:
            row["epoch"] = int(row["epoch"])
        best = min(log_rows, key=lambda r: r["val_loss_mm"])
        best_val, best_epoch = best["val_loss_mm"], best["epoch"]
        log(f"finish: {len(log_rows)} epochs in {args.out}/log.csv, best epoch {best_epoch}", flush=True)
    for epoch in range(1, 0 if args.finish else args.epochs + 1):
        if args.max_minutes and epoch > 1:
            mean_epoch = (time.time() - t_start) / (epoch - 1)
            if ddp.broadcast(float(time.time() - t_start + mean_epoch > args.max_minutes * 60)):
                log(f"time budget of {args.max_minutes:g} min reached after {epoch - 1} epochs", flush=True)
                break
        t_epoch = time.time()
        set_train(net, frozen_bn)
        perm = torch.randperm(len(train), generator=generator).to(device)
        loss_sum = torch.zeros((), device=device)
        for step in range(steps):
            index = perm[step * batch:(step + 1) * batch][ddp.rank::ddp.world]
            u, target = train.inputs(index), train.distance[index] / OUTPUT_SCALE
            with autocast(device, precision):
                pred = net(u)
            loss = loss_fn(pred.float(), target)
            optimizer.zero_grad(set_to_none=True)
            scaler.scale(loss).backward()
            scaler.step(optimizer)
            scaler.update()
            loss_sum += loss.detach()
            now = time.time()
            if ddp.main and now - last_print > 30:
                done = (epoch - 1) * steps + step + 1
                eta = (now - t_start) / done * (args.epochs * steps - done)
                print(f"  epoch {epoch} step {step + 1}/{steps} loss {loss.item():.3f} mm, ETA {fmt_seconds(eta)}", flush=True)
                last_print = now
        if ddp.world > 1:
            ddp.dist.all_reduce(loss_sum)
            loss_sum /= ddp.world
        train_loss = loss_sum.item() / steps
        val_loss = ddp.broadcast(validation_loss() if ddp.main else 0.0)
        scheduler.step(val_loss)
        lr = optimizer.param_groups[0]["lr"]
        if not ddp.main:
            continue
        if val_loss < best_val:
            best_val, best_epoch = val_loss, epoch
            torch.save({"model": model.state_dict(), "architecture": model.architecture(), "epoch": epoch,
                        "val_loss_mm": val_loss, "dataset": dataset_record, "frozen_batchnorm": frozen_bn}, ckpt_path)
        elapsed = time.time() - t_start
        eta = elapsed / epoch * (args.epochs - epoch)
        log_rows.append({"epoch": epoch, "train_loss_mm": train_loss, "val_loss_mm": val_loss, "lr": lr,
                         "seconds": time.time() - t_epoch})
        print(f"epoch {epoch}/{args.epochs} train {train_loss:.3f} mm val {val_loss:.3f} mm lr {lr:.1e} "
              f"({time.time() - t_epoch:.1f} s{', best' if best_epoch == epoch else ''}) ETA {fmt_seconds(eta)}",
              flush=True)
        last_print = time.time()
        with open(os.path.join(args.out, "log.csv"), "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=list(log_rows[0].keys()))
            w.writeheader()
            w.writerows(log_rows)
    wall = sum(row["seconds"] for row in log_rows) if args.finish else time.time() - t_start
    if not ddp.main:
        ddp.close()
        return None
    plot(log_rows, os.path.join(args.out, "loss.png"),
         "L1" if args.over_weight == 1.0 else f"pinball loss ({1 / (1 + args.over_weight):.0%} quantile near the surface)")

    model, ckpt = exporter.load_checkpoint(ckpt_path)
    model = model.to(device)
    test_errors = evaluate(model, test, device, "fp32", max(batch, 8192)).double().numpy()
    results = {"test_mae_mm": float(test_errors.mean()), "test_std_mm": float(test_errors.std()),
               "test_p99_mm": float(np.percentile(test_errors, 99)), "test_points": int(len(test_errors)),
               "best_epoch": best_epoch, "best_val_loss_mm": best_val, "epochs": len(log_rows),
               "wall_seconds": wall, "precision": precision, "device": device.type, "threads": args.threads,
               "processes": ddp.world,
               "architecture": f"{args.blocks}x{args.width}", "batch": batch, "steps_per_epoch": steps,
               "loss": "L1 on signed distance in mm" + (
                   f", weight {args.near_weight:g} within {args.near_band:g} m" if args.near_weight != 1.0 else "") + (
                   f", over-predictions within {args.near_band:g} m weigh {args.over_weight:g}"
                   if args.over_weight != 1.0 else ""),
               "init": args.init,
               "bound_input": ds.bound, "motion_features": ds.features, "command": " ".join([sys.executable] + sys.argv),
               "torch": torch.__version__, "dataset": dataset_record}
    with open(os.path.join(args.out, "results.json"), "w") as f:
        json.dump(results, f, indent=1)
    print(f"test: MAE {results['test_mae_mm']:.3f} +- {results['test_std_mm']:.3f} mm, p99 {results['test_p99_mm']:.3f} mm "
          f"over {len(test_errors)} points (best epoch {best_epoch}, {fmt_seconds(wall)} of training)", flush=True)
    ckpt["training"] = results
    torch.save(ckpt, ckpt_path)

    if not args.no_export:
        model = model.cpu()
        for name, fp16 in (("model.safetensors", False), ("model-fp16.safetensors", True)):
            exporter.export(model, os.path.join(args.out, name), ds.robot, ds.robot_hash, ds.motion_type, results, fp16)
        # Golden parity data: the first test motions against points of theirs.
        k = min(4, test.motions.shape[0])
        sel = torch.arange(0, len(test), max(1, len(test) // 64))[:64]
        # A bound-input model's golden grid gives each point its own b for every motion: the parity
        # test checks the arithmetic on given inputs (b of other pairs would need the robot).
        golden_bound = None if test.bound is None else np.tile(test.bound[sel].cpu().numpy(), (k, 1))
        exporter.write_golden(model, os.path.join(args.out, "golden.json"), test.points[sel].cpu().numpy(),
                              test.motions[:k].cpu().numpy(), "model.safetensors", golden_bound)
        print(f"export: {args.out}/model.safetensors, model-fp16.safetensors, golden.json", flush=True)
    ddp.close()
    return results


if __name__ == "__main__":
    # glibc's malloc mmaps and unmaps every buffer over its (dynamic, <= 32 MB) threshold; PyTorch's
    # large activations then churn page faults and a forward pass can take 3x as long (PLATFORM.md).
    # The environment variable has to be there when the process starts, hence the re-exec.
    if "MALLOC_MMAP_THRESHOLD_" not in os.environ:
        os.environ["MALLOC_MMAP_THRESHOLD_"] = "2000000000"
        os.execv(sys.executable, [sys.executable] + sys.argv)
    main()
