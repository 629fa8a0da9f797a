#!/usr/bin/env bash
# A/B timing of NeRF training between two glassgrasp binaries: they alternate on the same
# 600-step command RUNS times each (the host's speed drifts over minutes, so back-to-back
# alternation is the fair comparison), then the best run of each is printed.
#   bash scripts/nerf-ab.sh <glassgrasp A> <glassgrasp B> <transforms.json> [runs, default 3]
set -euo pipefail
if [ $# -lt 3 ]; then
  echo "usage: $0 <glassgrasp A> <glassgrasp B> <transforms.json> [runs]" >&2
  exit 2
fi
a=$1 b=$2 data=$3 runs=${4:-3}
for f in "$a" "$b"; do [ -x "$f" ] || { echo "$0: $f is not an executable" >&2; exit 2; }; done
[ -f "$data" ] || { echo "$0: no transforms.json at $data" >&2; exit 2; }
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
for i in $(seq "$runs"); do
  for label in A B; do
    bin=$a; [ $label = B ] && bin=$b
    line=$("$bin" nerf train --data "$data" --out "$work/$label" --steps 600 --holdout-every 0 2>&1 | grep "samples/s")
    echo "$label run $i: $line"
    echo "$line" | sed -E 's/.*: ([0-9]+) k samples\/s.*/\1/' >> "$work/$label.rates"
  done
done
for label in A B; do echo "best $label: $(sort -n "$work/$label.rates" | tail -1) k samples/s"; done
