#!/usr/bin/env bash
# The ablation of the paper's Table 3 at CPU scale: the five variants of
# `rdsr-train sd` trained from the same seed for the same number of steps
# on the Princeton four-legs category (PSB 381-400, dealt 16/2/2 by the prep
# stage, 108 samples an object) with one frozen SR-Net, then `rdsr-eval`
# of each on the 216 test samples (no test-time refinement: the networks
# alone) beside the sphere and the inflation.
# Writes tests/bench/results/ablation.md.
#
#   tests/bench/sd_ablation.sh [PSB_ZIP] [STEPS]
#
# `make fourleg` runs it with its own presets and work folder (the shards
# and SR-Net it trained). Environment: SD_CONFIG, SR_CONFIG, SR_STEPS, WORK,
# VARIANTS (default: all five), RESULT; SKIP_DATA=1 uses $WORK/out/shards
# as they are. A finished training is not run again and an interrupted
# one resumes; an eval folder with its samples.csv is kept.
set -euo pipefail
ZIP=${1:-../shared/data/MeshsegBenchmark-1.0.zip}
STEPS=${2:-800}
SD_CONFIG=${SD_CONFIG:-configs/sd-fourleg.toml}
SR_CONFIG=${SR_CONFIG:-configs/sr-fourleg.toml}
SR_STEPS=${SR_STEPS:-2000}
WORK=${WORK:-/tmp/rdsr-ablation}
BIN=target/release
RESULT=${RESULT:-tests/bench/results/ablation.md}
VARIANTS=${VARIANTS:-baseline conf srnet nd full}
t0=$(date +%s)
make --no-print-directory bins
if [ "${SKIP_DATA:-0}" != 1 ]; then
  [ -f "$ZIP" ] || { echo "sd_ablation: $ZIP not found" >&2; exit 2; }
  mkdir -p "$WORK/col"
  unzip -q -j -o "$ZIP" $(for i in $(seq 381 400); do echo "MeshsegBenchmark-1.0/data/off/$i.off"; done) -d "$WORK/col"
  make --no-print-directory render COLLECTION="$WORK/col" OUT="$WORK/out" -j2 > "$WORK/render.log"
fi
SHARDS="$WORK/out/shards"
. tests/bench/fourleg_lib.sh
trained "$WORK/runs/sr" "$SR_STEPS" || $BIN/rdsr-train sr --config "$SR_CONFIG" --shards "$SHARDS" --out "$WORK/runs/sr" \
  --steps "$SR_STEPS" --resume --quiet
for v in $VARIANTS; do
  run="$WORK/runs/abl$STEPS-$v"
  trained "$run" "$STEPS" || $BIN/rdsr-train sd --config "$SD_CONFIG" --shards "$SHARDS" --sr "$WORK/runs/sr" \
    --out "$run" --variant "$v" --steps "$STEPS" --resume --quiet
  ev "abl$STEPS-$v" --method sdnet --model "$run" --refine 0
done
ev sphere --method sphere
ev inflate --method inflate
python3 - "$WORK" "$STEPS" "$SD_CONFIG" "$SR_CONFIG" "$SR_STEPS" "$(( $(date +%s) - t0 ))" "$VARIANTS" > "$RESULT.tmp" <<'PY'
import datetime, json, os, statistics, sys
sys.path.insert(0, "tests/bench")
from benchlib import METRICS_HEAD, cpu_model, eval_rows, metrics_cells
work, steps, sd_config, sr_config, sr_steps, secs = sys.argv[1], int(sys.argv[2]), sys.argv[3], sys.argv[4], int(sys.argv[5]), int(sys.argv[6])
variants = sys.argv[7].split()
paper = {"baseline": ("0.015", "10.5"), "full": ("0.014", "8.7")}
rows = lambda folder: eval_rows(work, folder)
def train_minutes(v):
    try:
        return f"{json.load(open(f'{work}/runs/abl{steps}-{v}/summary.json'))['seconds'] / 60:.1f}"
    except (OSError, KeyError, ValueError):
        return "-"
print("# Ablation at CPU scale (the paper's Table 3, four-legs)\n")
print(f"Measured {datetime.date.today()} on {os.cpu_count()} cores ({cpu_model()}) by `tests/bench/sd_ablation.sh`")
print(f"(`make fourleg` runs it). Princeton four-legs (PSB 381-400, 16/2/2 objects, 108 samples each): every variant")
print(f"trains `{sd_config}` for **{steps} steps** (batch 8, its learning-rate schedule over those steps) from the same")
print(f"seed, with the same frozen SR-Net (`{sr_config}`, {sr_steps} steps on the same shards); `rdsr-eval --refine 0`")
print(f"(the networks alone) on the 216 test samples, 2000 points a surface, the IoUs from hard silhouettes.")
print(f"The paper trains 800 epochs at 128x128 on eight V100s: these figures are a CPU-budget ranking, not a")
print(f"reproduction. Whole script: {secs / 60:.0f} min (trainings already finished are not counted again).\n")
print(f"| method | {METRICS_HEAD} | train min | paper depth / normal |")
print("|---|---:|---:|---:|---:|---:|---:|---:|---:|---|")
for m in ["sphere", "inflate"] + variants:
    rs = rows(m if m in ("sphere", "inflate") else f"abl{steps}-{m}")
    if not rs:
        continue
    pd = paper.get(m, ("-", "-"))
    t = train_minutes(m) if m in variants else "-"
    print(f"| {m} | {metrics_cells(rs)} | {t} | {pd[0]} / {pd[1]} |")
# The paired comparison the paper's ordering is about: full against baseline, sample by sample.
a, b = rows(f"abl{steps}-full"), rows(f"abl{steps}-baseline")
if a and b:
    by = {r["key"]: r for r in b}
    pairs = [(float(r["normal_distance_deg"]), float(by[r["key"]]["normal_distance_deg"])) for r in a if r["key"] in by]
    wins = sum(1 for x, y in pairs if x < y)
    d = sorted(x - y for x, y in pairs)
    print(f"\n`full` against `baseline`, sample by sample: normal distance lower on {wins} of {len(pairs)} samples; "
          f"median difference {statistics.median(d):+.1f} deg (full minus baseline).")
print("\nMeans over the test samples (each eval folder's report.md has medians and per-sample rows).")
print("What the ablation shows, and why at this scale: `learning.md`, section 8.")
PY
mv "$RESULT.tmp" "$RESULT"
cat "$RESULT"
