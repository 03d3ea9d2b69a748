#!/usr/bin/env bash
# The ablation of the paper's Table 3 at CPU scale (issue 10, "measured, not
# asserted"): the five variants of `rdsr-train sd` with the CPU preset and
# the same number of steps each, on the Princeton four-legs category (PSB
# 381-400, dealt 16/2/2 by the prep stage, 108 samples an object), then
# `rdsr-eval` on its test split beside the sphere and the inflation.
# Writes tests/bench/results/ablation.md.
#
#   tests/bench/sd_ablation.sh [PSB_ZIP] [STEPS]
#
# VARIANTS (default: all five) picks the variants trained; the eval folders
# (report.md, gallery.png, plots) stay under $WORK/eval.
set -euo pipefail
ZIP=${1:-../shared/data/MeshsegBenchmark-1.0.zip}
STEPS=${2:-200}
SR_STEPS=${SR_STEPS:-300}
WORK=${WORK:-/tmp/rdsr-ablation}
BIN=target/release
RESULT=${RESULT:-tests/bench/results/ablation.md}
mkdir -p "$WORK/col"
unzip -q -j -o "$ZIP" $(for i in $(seq 381 400); do echo "MeshsegBenchmark-1.0/data/off/$i.off"; done) -d "$WORK/col"
make --no-print-directory render COLLECTION="$WORK/col" OUT="$WORK/out" -j2 > "$WORK/render.log"
make --no-print-directory bins
SHARDS="$WORK/out/shards"
t0=$(date +%s)
[ -e "$WORK/runs/sr/checkpoints/latest" ] || \
  $BIN/rdsr-train sr --config configs/sr-small.toml --shards "$SHARDS" --out "$WORK/runs/sr" --steps "$SR_STEPS" --quiet
VARIANTS=${VARIANTS:-baseline conf srnet nd full}
for v in $VARIANTS; do
  s=$(date +%s)
  [ -e "$WORK/runs/sd-$v/checkpoints/latest" ] || \
    $BIN/rdsr-train sd --config configs/sd-small.toml --shards "$SHARDS" --sr "$WORK/runs/sr" \
      --out "$WORK/runs/sd-$v" --variant "$v" --steps "$STEPS" --quiet
  echo "$v $(( $(date +%s) - s ))" >> "$WORK/train_seconds.txt"
  $BIN/rdsr-eval --shards "$SHARDS" --split test --method sdnet --model "$WORK/runs/sd-$v" \
    --points 2000 --quiet --out "$WORK/eval/$v"
done
for m in sphere inflate; do
  $BIN/rdsr-eval --shards "$SHARDS" --split test --method $m --points 2000 --quiet --out "$WORK/eval/$m"
done
python3 - "$WORK" "$STEPS" "$SR_STEPS" "$(( $(date +%s) - t0 ))" "$VARIANTS" > "$RESULT" <<'PY'
import csv, statistics, sys, platform, os, datetime
work, steps, sr_steps, secs = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4])
variants = sys.argv[5].split()
paper = {"baseline": ("0.015", "10.5"), "full": ("0.014", "8.7")}
times = dict(l.split() for l in open(f"{work}/train_seconds.txt")) if os.path.exists(f"{work}/train_seconds.txt") else {}
cpu = next((l.split(":", 1)[1].strip() for l in open("/proc/cpuinfo") if l.startswith("model name")), "?")
if len(variants) == 5:
    print("# Ablation at CPU scale (the paper's Table 3, four-legs)\n")
else:
    print(f"# Four-legs at CPU scale: {', '.join(variants)} against the sphere and the inflation\n")
print(f"Measured {datetime.date.today()} on {os.cpu_count()} cores ({cpu}) by `tests/bench/sd_ablation.sh`.")
print(f"Princeton four-legs (PSB 381-400, 16/2/2 objects, 108 samples each): every variant trains the CPU preset")
print(f"(`configs/sd-small.toml`, 32x32, batch 8) for {steps} steps from the same seed, with the same frozen SR-Net")
print(f"(`configs/sr-small.toml`, {sr_steps} steps on the same shards); `rdsr-eval` on the 216 test samples")
print(f"(2000 points a surface). The paper trains 800 epochs at 128x128 on eight V100s: these figures are a")
print(f"CPU-budget ranking, not a reproduction. Whole script: {secs/60:.0f} min.\n")
print("| method | depth error | mask IoU | normal distance, deg | Chamfer-L2 | F@1% | F@2% | six-view IoU | train s | paper depth / normal |")
print("|---|---:|---:|---:|---:|---:|---:|---:|---:|---|")
for m in ["sphere", "inflate"] + variants:
    p = f"{work}/eval/{m}/samples.csv"
    if not os.path.exists(p):
        continue
    rows = list(csv.DictReader(open(p)))
    f = lambda k: statistics.fmean(float(r[k]) for r in rows if r[k] not in ("", "NaN", "nan"))
    pd = paper.get(m, ("-", "-"))
    print(f"| {m} | {f('depth_error'):.4f} | {f('mask_iou'):.3f} | {f('normal_distance_deg'):.1f} | {f('chamfer_l2'):.4f} "
          f"| {f('fscore_0.01'):.3f} | {f('fscore_0.02'):.3f} | {f('iou_mean'):.3f} | {times.get(m, '-')} | {pd[0]} / {pd[1]} |")
print("\nAll figures are means over the test samples (`rdsr-eval`'s report.md has medians and per-sample rows).")
PY
cat "$RESULT"
