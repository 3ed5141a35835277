#!/bin/bash
# The model-variant study of tools/train/README.md ("Variants"): each variant trained on the same
# dataset for the same wall time, one thread each, two at a time (this machine has two cores).
#
#   tools/train/variants.sh DATA OUT [MINUTES] [VARIANT ...]
#
# DATA must carry swept-label-bound's bound.npy (the bound variants read it; the plain ones ignore
# it). A variant is NAME:BLOCKS:WIDTH:SEED:FLAGS (FLAGS train.py flags, commas for spaces); with
# none given, the table's rows run. Every run writes OUT/NAME/ (log.csv, loss.png, results.json,
# model.safetensors ...) and its train.py output to OUT/NAME.log.
set -euo pipefail
if [ $# -lt 2 ]; then
  echo "usage: $0 DATA OUT [MINUTES] [NAME:BLOCKS:WIDTH:SEED:FLAGS ...]" >&2
  exit 2
fi
data=$1 out=$2 minutes=${3:-20}
shift $(( $# < 3 ? $# : 3 ))
variants=("$@")
if [ ${#variants[@]} -eq 0 ]; then
  variants=(
    plain-5x256-s0:5:256:0:
    bound-5x256-s0:5:256:0:--bound
    plain-5x256-s1:5:256:1:
    bound-5x256-s1:5:256:1:--bound
    bound-3x128-s0:3:128:0:--bound
    bound-3x128-s1:3:128:1:--bound
  )
fi
here=$(cd "$(dirname "$0")" && pwd)
mkdir -p "$out"
run() {
  local name blocks width seed flags
  IFS=: read -r name blocks width seed flags <<< "$1"
  # shellcheck disable=SC2086
  /usr/bin/python3 "$here/train.py" --data "$data" --out "$out/$name" --blocks "$blocks" --width "$width" \
    --epochs 200 --batch 8192 --threads 1 --precision bf16 --steps-per-epoch 200 --val-points 200000 \
    --seed "$seed" --max-minutes "$minutes" ${flags//,/ } > "$out/$name.log" 2>&1
  echo "variants: $name done: $(tail -n 2 "$out/$name.log" | head -n 1)"
}
total=${#variants[@]}
for ((i = 0; i < total; i += 2)); do
  echo "variants: runs $((i + 1))-$((i + 2 > total ? total : i + 2)) of $total, ETA $(( (total - i + 1) / 2 * minutes + 1 )) min"
  run "${variants[i]}" &
  if [ $((i + 1)) -lt "$total" ]; then run "${variants[i + 1]}" & fi
  wait
done
