#!/usr/bin/env bash
# ctest train_gpu_dry_run: tools/train/gpu.sh end to end on the CPU with tiny sizes (DRY_RUN=1), so
# that the first GPU window is never lost to a script that rotted. Usage: test_gpu_dry_run.sh SWEPT_GEN
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
work="$(mktemp -d /tmp/swept-gpu-dry-XXXXXX)"
trap 'rm -rf "$work"' EXIT
DRY_RUN=1 WORK="$work" SWEPT_GEN="$1" "$here/gpu.sh"
/usr/bin/python3 - "$work/out" <<'PY'
import json, math, os, sys
out = sys.argv[1]
summary = json.load(open(os.path.join(out, "summary.json")))
assert list(summary) == ["linear 2x16"], summary.keys()
r = summary["linear 2x16"]
assert math.isfinite(r["test_mae_mm"]) and r["test_points"] > 0 and r["epochs"] == 1, r
for f in ("model.safetensors", "model-fp16.safetensors", "golden.json", "log.csv"):
    assert os.path.getsize(os.path.join(out, f"linear-2x16-{f}")) > 0, f
print("gpu.sh dry run: every step ran, summary and exports are there")
PY
