#!/usr/bin/env bash
# bench/gpu.sh: the Vulkan engine on the GPU machine (NVIDIA H100/H200), in one prepared run.
#
# That machine has no package registry and none of our Debian libraries (PLATFORM.md), and our
# build needs Eigen, spdlog, CLI11, GTest, glslang and the Vulkan headers, so we build HERE and
# carry the binaries with the shared libraries they need (oneDNN, TBB, gomp, spdlog, fmt and the
# Vulkan loader; glibc and libstdc++ come from the GPU machine's newer Ubuntu), found through
# LD_LIBRARY_PATH. Two halves:
#
#   bench/gpu.sh prepare   here: a portable Release build (no -march=native: the GPU machine's
#                          CPU differs) of the GPU tests and swept-bench, packed into .gpu/
#                          (ignored by git) as one tar.xz of about 10 MiB.
#   bench/gpu.sh run       there, from the repository root, with .gpu carried:
#                            run(command="bench/gpu.sh run", carry=[".gpu"], timeout_s=540)
#                          finds the NVIDIA Vulkan driver, runs the feature tests and the parity
#                          tests on the GPU (cooperative-matrix path where the device has it, then
#                          the portable path), culling and bound-input networks (b computed on the
#                          device) against the CPU, then prints Table III. Logs go to $OUT when set.
#
# Knobs (environment): GPU_SH_DEVICE (default gpu; "cpu" dry-runs on lavapipe here),
# GPU_SH_LATENCY_ARGS (swept-bench latency flags; default the whole table, 100 runs, at most 3 s
# per cell), GPU_SH_PORTABLE_ARGS (the same for the portable-shader rerun of 5x512fp16) and
# GPU_SH_BOXWORLD_ARGS / GPU_SH_BINPICK_ARGS (the experiments with --evaluator vulkan; they cull
# with the swept bound on the device by default and print the unculled network beside it),
# GPU_SH_SERVICE_ARGS (swept-bench service flags for sweptd on Vulkan, batching off and on),
# GPU_SH_PARITY_ARGS (gtest flags for the parity, culling and bound-input tests), GPU_SH_SKIP (steps to leave
# out, e.g. "binpick"), GPU_SH_PACK (the pack folder, default .gpu), GPU_SH_BUILD_DIR (default
# build-gpu), GPU_SH_UNPACK (where run unpacks, default /tmp/swept-gpu) and GPU_SH_NO_BUILD=1 (pack what GPU_SH_BUILD_DIR holds, building nothing: the suite's
# dry run, tests/gpu/gpu_sh_dry_run.sh, packs the test build that way). `run` exits non-zero when a
# step failed.
# Dry run here (about a minute on lavapipe):
#   VK_DRIVER_FILES=/usr/share/vulkan/icd.d/lvp_icd.x86_64.json GPU_SH_DEVICE=cpu \
#   GPU_SH_LATENCY_ARGS="--rows 5x512fp16 --points 300 --motions 1,3 --reps 2 --warmup 0 --max-seconds 1" \
#   GPU_SH_PORTABLE_ARGS="--rows 5x512fp16 --points 300 --motions 1 --reps 2 --warmup 0" bench/gpu.sh run
set -uo pipefail

root=$(cd "$(dirname "$0")/.." && pwd)
pack=${GPU_SH_PACK:-$root/.gpu}
build=${GPU_SH_BUILD_DIR:-build-gpu}
bins="test_vk_features test_vk_engine test_vk_culling test_vk_bound_input swept-bench swept-gen sweptd"

prepare() {
  set -e
  cd "$root"
  # --as-needed: only the libraries a binary uses become its dependencies (swept_core's robot and
  # mesh libraries are linked but unused by these three).
  if [[ ${GPU_SH_NO_BUILD:-0} != 1 ]]; then
    cmake -S . -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=Release -DSWEPT_NATIVE=OFF \
      -DCMAKE_EXE_LINKER_FLAGS=-Wl,--as-needed >/dev/null
    # shellcheck disable=SC2086
    cmake --build "$build" -j2 --target $bins
  fi
  local stage
  stage=$(mktemp -d)
  mkdir -p "$stage/bin" "$stage/lib"
  # swept-gen travels too: tools/train/gpu.sh generates its dataset there from this pack.
  for b in $bins; do
    cp "$build/bin/$b" "$stage/bin/"
    strip "$stage/bin/$b"
  done
  # Every shared library outside glibc and the GCC runtime, by soname (oneDNN for the cpu
  # backend, TBB, gomp, spdlog, fmt, the Vulkan loader).
  for lib in $(ldd "$stage"/bin/* | awk '/=>/ {print $3}' | sort -u); do
    case $(basename "$lib") in
      libc.so*|libm.so*|libdl.so*|libpthread.so*|librt.so*|ld-linux*|libstdc++.so*|libgcc_s.so*) ;;
      *) cp -L "$lib" "$stage/lib/$(basename "$lib")" ;;
    esac
  done
  git -C "$root" rev-parse HEAD >"$stage/commit"
  git -C "$root" status --porcelain | grep -q . && echo "(uncommitted changes)" >>"$stage/commit"
  rm -rf "$pack"
  mkdir -p "$pack"
  tar -C "$stage" -cJf "$pack/swept-gpu.tar.xz" .  # xz: oneDNN alone is 40 MB, 64 MiB travel
  echo "packed $(du -sh "$stage" | cut -f1) as $(du -h "$pack/swept-gpu.tar.xz" | cut -f1) into $pack (commit $(head -1 "$stage/commit")):"
  ls "$stage/bin" "$stage/lib"
  rm -rf "$stage"
}

run() {
  cd "$root"
  [[ -f $pack/swept-gpu.tar.xz ]] || { echo "gpu.sh: $pack is missing: run 'bench/gpu.sh prepare' here and carry .gpu"; exit 2; }
  local bin=${GPU_SH_UNPACK:-/tmp/swept-gpu}
  rm -rf "$bin" && mkdir -p "$bin" && tar -C "$bin" -xJf "$pack/swept-gpu.tar.xz"
  local log=${OUT:-/tmp}/gpu-sh
  mkdir -p "$log"
  export LD_LIBRARY_PATH=$bin/lib${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}
  export XDG_RUNTIME_DIR=${XDG_RUNTIME_DIR:-/tmp}
  export SWEPT_VK_DEVICE=${GPU_SH_DEVICE:-gpu}
  if [[ -z ${VK_DRIVER_FILES:-} && $SWEPT_VK_DEVICE != cpu ]]; then
    for icd in /usr/local/nvidia/share/vulkan/icd.d/nvidia_icd.json /usr/share/vulkan/icd.d/nvidia_icd.json \
               /etc/vulkan/icd.d/nvidia_icd.json; do
      [[ -f $icd ]] && { export VK_DRIVER_FILES=$icd; break; }
    done
  fi
  echo "gpu.sh: binaries of commit $(cat "$bin/commit"); VK_DRIVER_FILES=${VK_DRIVER_FILES:-<loader default>}"
  nvidia-smi -L 2>/dev/null || echo "(no nvidia-smi)"

  local status=()
  step() {  # step <name> <timeout s> <command...>: runs, logs, records pass/fail, never aborts
    local name=$1 limit=$2
    shift 2
    echo "=== $name"
    local t0=$SECONDS
    timeout "$limit" "$@" >"$log/$name.log" 2>&1
    local rc=$?
    tail -n 40 "$log/$name.log"
    status+=("$name: $([[ $rc == 0 ]] && echo pass || echo "FAIL (rc $rc)") in $((SECONDS - t0)) s")
  }
  skip() { [[ " ${GPU_SH_SKIP:-} " == *" $1 "* ]]; }
  local parity_args=${GPU_SH_PARITY_ARGS:-}
  step features 60 "$bin/bin/test_vk_features"
  # shellcheck disable=SC2086
  step parity 120 "$bin/bin/test_vk_engine" $parity_args
  # shellcheck disable=SC2086
  step parity-portable 120 env SWEPT_VK_COOPMAT=0 "$bin/bin/test_vk_engine" $parity_args
  # Culling on the device (bound, prefix sum, compaction) against the CPU path.
  # shellcheck disable=SC2086
  step culling 120 "$bin/bin/test_vk_culling" $parity_args
  # Networks that take the bound as input (issue 12): b on the device against the CPU's, and
  # parity in every precision (the device's sqrt and fused multiply-adds are its own here).
  # shellcheck disable=SC2086
  step bound-input 120 "$bin/bin/test_vk_bound_input" $parity_args
  local table_args=${GPU_SH_LATENCY_ARGS:---reps 100 --warmup 10 --max-seconds 3}
  local portable_args=${GPU_SH_PORTABLE_ARGS:---rows 5x512fp16 --reps 100 --warmup 10 --max-seconds 3}
  # shellcheck disable=SC2086
  step latency 200 "$bin/bin/swept-bench" latency --backends vulkan $table_args
  # The portable fp16 block shader beside the cooperative-matrix one.
  # shellcheck disable=SC2086
  step latency-portable 60 "$bin/bin/swept-bench" latency --backends vulkan --no-coopmat $portable_args
  # The paper's two experiments with the network on the GPU (quick: the device time is short).
  local box_args=${GPU_SH_BOXWORLD_ARGS:---scenes 10 --fp16}
  local bin_args=${GPU_SH_BINPICK_ARGS:---scenes 5 --fp16}
  # shellcheck disable=SC2086
  skip boxworld || step boxworld 150 "$bin/bin/swept-bench" boxworld --model assets/models/kr6r900_linear.safetensors \
    --evaluator vulkan $box_args
  # sweptd with the Vulkan backend (one device queue): round trips of 1, 4 and 16 clients with
  # request batching off (limits.batch_requests 1) and on (16). Loopback DDS; the daemon is a
  # child process beside swept-bench. Paths are absolute: the build's own are this machine's.
  local service_args=${GPU_SH_SERVICE_ARGS:---points 1000 --motions 8 --requests 20 --clients 1 4 16}
  # shellcheck disable=SC2086
  skip service || step service 200 env CYCLONEDDS_URI="file://$PWD/tests/integration/cyclonedds-loopback.xml" \
    "$bin/bin/swept-bench" service --backend vulkan --workers 1 --batch 1 16 --soak 0 \
    --model "$PWD/assets/models/kr6r900_linear.safetensors" --robot "$PWD/assets/robots/kr6r900/kr6r900.urdf" $service_args
  if [[ -f assets/models/kr6r900_gripper_spline_bound.safetensors ]] && ! skip binpick; then
    # shellcheck disable=SC2086
    step binpick 150 "$bin/bin/swept-bench" binpick --model assets/models/kr6r900_gripper_spline_bound.safetensors \
      --evaluator vulkan $bin_args
  fi
  echo "=== summary"
  printf '%s\n' "${status[@]}"
  echo
  sed -n '/^## Latency/,$p' "$log/latency.log"
  echo "portable block shader:"
  grep '^| vulkan' "$log/latency-portable.log" || true
  [[ -f $log/service.log ]] && { echo; echo "service (vulkan, batch 1 = off):"; grep '^| \|^sweptd\|^model' "$log/service.log"; }
  for t in boxworld binpick; do
    [[ -f $log/$t.log ]] && { echo; echo "$t:"; sed -n '/^Box world\|^Bin picking/,$p' "$log/$t.log"; }
  done
  ! printf '%s\n' "${status[@]}" | grep -q FAIL
}

case ${1:-} in
  prepare) prepare ;;
  run) run ;;
  *) echo "usage: bench/gpu.sh prepare|run   (see the header of this script)"; exit 2 ;;
esac
