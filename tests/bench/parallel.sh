#!/usr/bin/env bash
# The cost of data-parallel training on this machine: `rdsr-train sr` at the
# small preset on the example data's shards, 1 and 2 replicas (--devices),
# STEPS steps, RUNS runs each; the median step time from each run's
# summary.json. Writes tests/bench/results/parallel.md. On 2 cores 2
# replicas are not expected to be faster: it shows the overhead (a thread
# each, the gradients through burn-collective's all-reduce on the host).
set -euo pipefail
cd "$(dirname "$0")/../.."
SHARDS=${SHARDS:-build/shards}
STEPS=${STEPS:-40}
RUNS=${RUNS:-3}
OUT=tests/bench/results/parallel.md
BIN=target/release/rdsr-train
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
# One epoch of the example data is longer than STEPS steps: no validation inside the timing.
declare -A median
for d in 1 2; do
  times=()
  for r in $(seq "$RUNS"); do
    "$BIN" sr --config configs/sr-small.toml --shards "$SHARDS" --out "$work/d$d-r$r" \
      --steps "$STEPS" --devices "$d" --quiet > "$work/d$d-r$r.log" 2>&1
    # summary.json: samples_per_s of the training steps; batch 8 a step.
    t=$(python3 -c "import json,sys; s=json.load(open(sys.argv[1])); print(8.0/s['samples_per_s'])" "$work/d$d-r$r/summary.json")
    times+=("$t")
    echo "devices $d run $r: $t s a step"
  done
  median[$d]=$(printf '%s\n' "${times[@]}" | sort -g | awk '{a[NR]=$1} END {print a[int((NR+1)/2)]}')
done
ratio=$(python3 -c "print(f'{${median[2]}/${median[1]}:.2f}')")
cpu=$(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ //')
{
  echo "# Data-parallel training: step time with 1 and 2 replicas"
  echo
  echo "\`make bench-parallel\` (\`tests/bench/parallel.sh\`), $(date -u +%Y-%m-%d), commit $(git rev-parse --short HEAD)."
  echo "$(nproc) cores ($cpu). \`rdsr-train sr --config configs/sr-small.toml\` (32x32, batch 8) on the"
  echo "example data's shards, $STEPS steps, the median of $RUNS runs; the step time is the batch over"
  echo "the run's training samples per second (\`summary.json\`)."
  echo
  echo "| replicas (\`--devices\`) | median step (s) | against 1 |"
  echo "|---|---|---|"
  printf '| 1 | %.4f | 1.00 |\n' "${median[1]}"
  printf '| 2 | %.4f | %s |\n' "${median[2]}" "$ratio"
  echo
  echo "Each replica computes its half of the batch on its own thread; Burn's CPU kernels"
  echo "run on that thread's pool, so 2 replicas share the 2 cores between them instead"
  echo "of each kernel using both. The gradients (one flat vector a step) go through"
  echo "burn-collective's all-reduce on the host. Above 1, the ratio is that overhead."
} > "$OUT"
cat "$OUT"
