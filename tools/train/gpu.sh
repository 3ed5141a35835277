#!/usr/bin/env bash
# One command for the GPU machine: generate a paper-sized dataset with build/bin/swept-gen, train
# the paper's models with that machine's CUDA PyTorch 2.x, and print a table like Table II last.
#
#   tools/train/gpu.sh                 # the paper: 20,000 motions (swept-gen's default densities),
#                                      # LINEAR and SPLINE, models 5x512 11x512 11x1024, 200 epochs (hours)
#   QUICK=1 tools/train/gpu.sh         # a ~10 minute smoke run: 2,000 LINEAR motions, 5x512, 10 epochs
#   DRY_RUN=1 tools/train/gpu.sh       # seconds, on this CPU: 10 tiny motions, a 2x16 model, 1 epoch;
#                                      # every step of the real run (ctest train_gpu_dry_run runs it)
#
# Knobs (environment): MOTIONS, MOTION_TYPES ("linear spline"), MODELS ("5x512 11x512 11x1024"),
# EPOCHS, MINUTES (time budget per model, default 10: the paper's models each within 10 minutes of
# one H100), BATCH, SEED, THREADS, GPUS (processes per model: data-parallel under torchrun when > 1,
# default every GPU), ROBOT (URDF), GEN_ARGS (extra swept-gen options, e.g. densities),
# WORK (scratch dir, default /tmp/swept-gpu), OUT (where results go; the device runner collects $OUT).
#
# The machine has no package registry and no apt (PLATFORM.md): nothing is installed here. It needs
# swept-gen built without our Debian libraries on that machine: `bench/gpu.sh prepare` (here) packs
# it with its shared libraries into .gpu, which this script unpacks when build/bin/swept-gen is not
# there (SWEPT_GEN overrides both); and a python3 with torch and numpy; matplotlib is optional
# there (train.py only needs it for loss.png). The dataset is generated here because a
# paper-sized one (~90 M points, ~2 GB) cannot travel. At most 8 files of 16 MiB come back, so
# $OUT gets the summary, the logs and the 5x512 exports, not the big models.
set -euo pipefail

repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
if [ "${QUICK:-0}" = 1 ]; then
  : "${MOTIONS:=2000}" "${MOTION_TYPES:=linear}" "${MODELS:=5x512}" "${EPOCHS:=10}"
fi
DRY_RUN="${DRY_RUN:-0}"
if [ "$DRY_RUN" = 1 ]; then
  : "${MOTIONS:=10}" "${MOTION_TYPES:=linear}" "${MODELS:=2x16}" "${EPOCHS:=1}" "${BATCH:=256}" "${THREADS:=1}" "${GPUS:=1}"
  : "${GEN_ARGS:=--box-density 0.02 --surface-density 0.01 --surface-cell 0.04 --surface-tolerance 0.004 --quiet}"
  : "${PYTHON:=/usr/bin/python3}"
fi
MOTIONS="${MOTIONS:-20000}"
ROBOT="${ROBOT:-$repo/assets/robots/kr6r900/kr6r900.urdf}"
GEN_ARGS="${GEN_ARGS:-}"
MOTION_TYPES="${MOTION_TYPES:-linear spline}"
MODELS="${MODELS:-5x512 11x512 11x1024}"
EPOCHS="${EPOCHS:-200}"
MINUTES="${MINUTES:-10}"
BATCH="${BATCH:-4096}"
SEED="${SEED:-1}"
THREADS="${THREADS:-$(nproc)}"
WORK="${WORK:-/tmp/swept-gpu}"
OUT="${OUT:-$WORK/out}"
PYTHON="${PYTHON:-python3}"
mkdir -p "$WORK" "$OUT"

# swept-gen: a build here, else the one bench/gpu.sh prepare packed into .gpu (carried with
# run(..., carry=[".gpu"])), with its libraries beside it.
gen="${SWEPT_GEN:-$repo/build/bin/swept-gen}"
if [ ! -x "$gen" ] && [ -f "$repo/.gpu/swept-gpu.tar.xz" ]; then
  pack="$WORK/pack"
  rm -rf "$pack" && mkdir -p "$pack" && tar -C "$pack" -xJf "$repo/.gpu/swept-gpu.tar.xz"
  export LD_LIBRARY_PATH="$pack/lib${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"
  gen="$pack/bin/swept-gen"
  echo "gpu.sh: swept-gen from .gpu (commit $(head -1 "$pack/commit"))"
fi
if [ ! -x "$gen" ]; then
  echo "gpu.sh: $gen is missing: build it here, or run 'bench/gpu.sh prepare' and carry .gpu" >&2
  exit 2
fi
if ! "$gen" --help >/dev/null 2>&1; then
  echo "gpu.sh: $gen does not start here; missing libraries:" >&2
  ldd "$gen" | grep 'not found' >&2 || true
  exit 2
fi
if [ "$DRY_RUN" = 1 ]; then
  device=cpu
  echo "gpu.sh: dry run on the CPU (tiny sizes): checks the steps, measures nothing"
else
  device=cuda
  "$PYTHON" - <<'EOF'
import torch
assert torch.cuda.is_available(), "gpu.sh: this python's torch sees no CUDA device"
print(f"gpu.sh: torch {torch.__version__} on {torch.cuda.get_device_name(0)} x{torch.cuda.device_count()}, "
      f"bf16 {torch.cuda.is_bf16_supported()}")
EOF
fi
GPUS="${GPUS:-$("$PYTHON" -c 'import torch; print(max(1, torch.cuda.device_count()))')}"
if [ "$GPUS" -gt 1 ]; then
  trainer=("$PYTHON" -m torch.distributed.run --standalone --nproc_per_node "$GPUS")
else
  trainer=("$PYTHON")
fi

t0=$(date +%s)
for motion in $MOTION_TYPES; do
  data="$WORK/data-$motion"
  if [ ! -f "$data/manifest.json" ]; then
    echo "gpu.sh: generating $MOTIONS $motion motions into $data"
    # swept-gen 0.1's options (tools/gen/main.cpp); an interrupted run in $data resumes.
    # shellcheck disable=SC2086
    "$gen" --robot "$ROBOT" --motion "$motion" --motions "$MOTIONS" --seed "$SEED" --threads "$THREADS" \
      --out "$data" $GEN_ARGS
  fi
  for arch in $MODELS; do
    blocks="${arch%x*}" width="${arch#*x}"
    run="$WORK/run-$motion-$arch"
    echo "gpu.sh: training $arch on $motion (at most $EPOCHS epochs and $MINUTES min, $GPUS process(es)) -> $run"
    "${trainer[@]}" "$repo/tools/train/train.py" --data "$data" --out "$run" --blocks "$blocks" --width "$width" \
      --epochs "$EPOCHS" --max-minutes "$MINUTES" --batch "$BATCH" --device "$device" --precision auto \
      --threads "$THREADS" --seed "$SEED" 2>&1 | tee "$run.log"
  done
done

# What comes back (<= 8 files): the summary, and the first model's export (5x512 LINEAR by default)
# with its golden file.
"$PYTHON" - "$WORK" "$OUT" "$MOTION_TYPES" "$MODELS" "$(( $(date +%s) - t0 ))" <<'EOF'
import json, os, shutil, sys
work, out, motions, models, wall = sys.argv[1], sys.argv[2], sys.argv[3].split(), sys.argv[4].split(), int(sys.argv[5])
rows = {}
for m in motions:
    for a in models:
        p = os.path.join(work, f"run-{m}-{a}", "results.json")
        if os.path.exists(p):
            rows[(m, a)] = json.load(open(p))
summary = {f"{m} {a}": r for (m, a), r in rows.items()}
json.dump(summary, open(os.path.join(out, "summary.json"), "w"), indent=1)
for f in ("model.safetensors", "model-fp16.safetensors", "golden.json", "log.csv"):
    src = os.path.join(work, f"run-{motions[0]}-{models[0]}", f)
    if os.path.exists(src):
        shutil.copy(src, os.path.join(out, f"{motions[0]}-{models[0]}-{f}"))
print(f"\nTest MAE (mm), mean +- std [p99]   (paper Table II, 5x512 LINEAR: 4.38 +- 5.67); {wall} s in all")
print(f"{'model':10s}" + "".join(f"{m.upper():>28s}" for m in motions))
for a in models:
    cells = []
    for m in motions:
        r = rows.get((m, a))
        cells.append(f"{r['test_mae_mm']:.2f} +- {r['test_std_mm']:.2f} [{r['test_p99_mm']:.1f}]" if r else "-")
    print(f"{a:10s}" + "".join(f"{c:>28s}" for c in cells))
EOF
