#!/usr/bin/env bash
# The suite's dry run of bench/gpu.sh: `prepare` packs this build's binaries (building nothing:
# GPU_SH_NO_BUILD=1, the suite has built them), `run` unpacks them and runs every step on lavapipe
# with tiny sizes, as the GPU machine would, so that the first device window is never lost to a
# script that rotted. Usage: gpu_sh_dry_run.sh BUILD_DIR. Fails when any step fails.
set -euo pipefail
build=$1
root=$(cd "$(dirname "$0")/../.." && pwd)
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
export GPU_SH_PACK=$tmp/pack GPU_SH_UNPACK=$tmp/unpacked GPU_SH_BUILD_DIR=$build GPU_SH_NO_BUILD=1
export XZ_OPT=-0  # the pack's compression level matters for the 64 MiB carry, not here
"$root/bench/gpu.sh" prepare
export OUT=$tmp/out VK_DRIVER_FILES=/usr/share/vulkan/icd.d/lvp_icd.x86_64.json XDG_RUNTIME_DIR=${XDG_RUNTIME_DIR:-/tmp}
export GPU_SH_DEVICE=cpu
export GPU_SH_LATENCY_ARGS="--rows 5x512fp16 --points 64 --motions 1 --reps 1 --warmup 0 --max-seconds 1"
export GPU_SH_PORTABLE_ARGS=$GPU_SH_LATENCY_ARGS
export GPU_SH_PARITY_ARGS="--gtest_filter=VkEngine.TiesGoToTheLowestIndex:VkCulling.FarCloudCostsNoNetworkWorkAndUnculledStillWorks:VkBoundInput.RefusesCallsWithoutBoundsByNameAndStaysUsable"
export GPU_SH_BOXWORLD_ARGS="--scenes 1 --goals 2 --permutations 5"
export GPU_SH_SERVICE_ARGS="--points 64 --motions 2 --requests 2 --clients 1 2"
export GPU_SH_SKIP="binpick"
"$root/bench/gpu.sh" run | tee "$tmp/run.log"
grep -q "culling: pass" "$tmp/run.log"
grep -q "bound-input: pass" "$tmp/run.log"
grep -q "PASSED  \] 1 test" "$OUT/gpu-sh/bound-input.log"  # the filter ran the bound-input test
grep -q "boxworld: pass" "$tmp/run.log"
grep -q "service: pass" "$tmp/run.log"
grep -q "^| 1 | 16 | " "$tmp/run.log"  # the daemon that batches answered its rows
grep -q "GCC-NN culled" "$tmp/run.log"
