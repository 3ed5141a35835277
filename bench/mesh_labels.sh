#!/bin/bash
# The label and motion rows of the README's "Mesh robots" table: swept-gen on the primitive KR6 and
# on kr6r900_mesh, one thread each, both labelling the same box (the one swept-gen picks for the
# KR6), in interleaved rounds so that both robots see the same minutes of the machine (one run of
# the mesh robot can differ from the next by 10 % on a shared machine).
#
#   bench/mesh_labels.sh [--rounds N] [--motions M] [--motion linear|spline] [--cpu K] [--build DIR]
#
# --cpu K pins every run to core K (taskset), for a machine whose cores do not run at one speed.
# Prints each run as it ends, then the medians and their ratio. Timing, not a test: it asserts
# nothing about the figures.
set -euo pipefail

rounds=3 motions=8 motion=linear cpu="" build=""
while [[ $# -gt 0 ]]; do
  case "$1" in
    --rounds) rounds="$2"; shift 2 ;;
    --motions) motions="$2"; shift 2 ;;
    --motion) motion="$2"; shift 2 ;;
    --cpu) cpu="$2"; shift 2 ;;
    --build) build="$2"; shift 2 ;;
    -h|--help) sed -n '2,11p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
    *) echo "mesh_labels.sh: unknown argument '$1' (expected --rounds, --motions, --motion, --cpu or --build)" >&2; exit 2 ;;
  esac
done
[[ "$rounds" =~ ^[1-9][0-9]*$ ]] || { echo "mesh_labels.sh: --rounds: expected a whole number >= 1, got '$rounds'" >&2; exit 2; }
[[ "$motions" =~ ^[1-9][0-9]*$ ]] || { echo "mesh_labels.sh: --motions: expected a whole number >= 1, got '$motions'" >&2; exit 2; }
[[ "$motion" == linear || "$motion" == spline ]] || { echo "mesh_labels.sh: --motion: expected linear or spline, got '$motion'" >&2; exit 2; }

root="$(cd "$(dirname "$0")/.." && pwd)"
gen="${build:-$root/build}/bin/swept-gen"
[[ -x "$gen" ]] || { echo "mesh_labels.sh: expected swept-gen at $gen (build first: tools/swept build, or --build DIR)" >&2; exit 2; }
pin=()
if [[ -n "$cpu" ]]; then
  command -v taskset > /dev/null || { echo "mesh_labels.sh: --cpu needs taskset (util-linux)" >&2; exit 2; }
  pin=(taskset -c "$cpu")
fi
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT

# One run: prints "labels/s motions/s" from swept-gen's last line.
run() {
  local urdf="$1"; shift
  rm -rf "$work/out"
  local line
  line="$("${pin[@]}" "$gen" --robot "$root/assets/robots/$urdf" --motion "$motion" --motions "$motions" --seed 1 \
          --threads 1 --out "$work/out" --quiet "$@" 2>&1 | tail -1)"
  local rate labels share
  rate="$(sed -n 's/.*threads: \([0-9.]*\) motions\/s.*/\1/p' <<< "$line")"
  labels="$(sed -n 's/.* \([0-9]*\) labels\/s.*/\1/p' <<< "$line")"
  share="$(sed -n 's/.*(\([0-9.]*%\) of all draws).*/\1/p' <<< "$line")"
  [[ -n "$rate" && -n "$labels" ]] || { echo "mesh_labels.sh: swept-gen did not finish: $line" >&2; exit 1; }
  echo "$labels $rate ${share:-?}"
}

# The KR6's box, from a first run's manifest, given to every run of both robots.
if ! "${pin[@]}" "$gen" --robot "$root/assets/robots/kr6r900/kr6r900.urdf" --motion "$motion" --motions 1 --seed 1 \
     --threads 1 --out "$work/box" --quiet > "$work/box.log" 2>&1; then
  echo "mesh_labels.sh: swept-gen failed on the KR6 (to find its box): $(tail -1 "$work/box.log")" >&2
  exit 1
fi
box="$(/usr/bin/python3 -c '
import json, sys
s = json.load(open(sys.argv[1]))["sampling"]
print(",".join(repr(v) for v in s["box_min_m"] + s["box_max_m"]))' "$work/box/manifest.json")"
echo "swept-gen, $motions $motion motions, 1 thread${cpu:+, core $cpu}, box $box"

kr6_labels=() kr6_rate=() mesh_labels=() mesh_rate=()
start=$SECONDS
for ((i = 1; i <= rounds; ++i)); do
  # (Each result taken into a variable first, so that a failed run stops the script.)
  result="$(run kr6r900/kr6r900.urdf "--box=$box")"
  read -r l r s <<< "$result"
  kr6_labels+=("$l"); kr6_rate+=("$r")
  result="$(run kr6r900_mesh/kr6r900_mesh.urdf "--box=$box")"
  read -r ml mr ms <<< "$result"
  mesh_labels+=("$ml"); mesh_rate+=("$mr")
  elapsed=$((SECONDS - start))
  eta=$((elapsed * (rounds - i) / i))
  printf 'round %d/%d: KR6 %s labels/s (%s motions/s, %s of draws infeasible), kr6r900_mesh %s labels/s (%s motions/s, %s), %s; ETA %ds\n' \
    "$i" "$rounds" "$l" "$r" "$s" "$ml" "$mr" "$ms" "$(awk -v a="$l" -v b="$ml" 'BEGIN { printf "%.2fx", a / b }')" "$eta"
done

median() { printf '%s\n' "$@" | sort -g | awk '{ v[NR] = $1 } END { print (NR % 2) ? v[(NR + 1) / 2] : (v[NR / 2] + v[NR / 2 + 1]) / 2 }'; }
kl="$(median "${kr6_labels[@]}")" kr="$(median "${kr6_rate[@]}")"
ml="$(median "${mesh_labels[@]}")" mr="$(median "${mesh_rate[@]}")"
echo
echo "| medians of $rounds | primitive KR6 | kr6r900_mesh | ratio |"
echo "| --- | --- | --- | --- |"
awk -v a="$kl" -v b="$ml" 'BEGIN { printf "| labels/s | %d | %d | %.2fx |\n", a, b, a / b }'
awk -v a="$kr" -v b="$mr" 'BEGIN { printf "| motions/s | %.2f | %.2f | %.2fx |\n", a, b, a / b }'
