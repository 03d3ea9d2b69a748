#!/usr/bin/env bash
# The four-legs model end to end at CPU scale (issue 16, `make fourleg`):
# the Princeton four-legs shards (PSB 381-400, dealt 16/2/2 by the prep
# stage), SR-Net (configs/sr-fourleg.toml) and the mesh generator
# (configs/sd-fourleg.toml, variant `full`) trained for a fixed number of
# steps, then `rdsr-eval` of the sphere, the inflation and the learned model
# on the 216 test samples -> tests/bench/results/fourleg.md (and the eval
# folders with galleries under $WORK/eval). Resumes: a finished stage is
# skipped, an interrupted training resumes from its newest checkpoint.
#
#   tests/bench/fourleg.sh [PSB_ZIP]
#
# SR_STEPS, SD_STEPS, VARIANT, WORK and RESULT override the defaults.
set -euo pipefail
ZIP=${1:-../shared/data/MeshsegBenchmark-1.0.zip}
SR_STEPS=${SR_STEPS:-3000}
SD_STEPS=${SD_STEPS:-3600}
VARIANT=${VARIANT:-full}
WORK=${WORK:-/tmp/fourleg}
BIN=target/release
RESULT=${RESULT:-tests/bench/results/fourleg.md}
[ -f "$ZIP" ] || { echo "fourleg: $ZIP not found (PSB=<MeshsegBenchmark-1.0.zip>)" >&2; exit 2; }
t0=$(date +%s)
make --no-print-directory bins
mkdir -p "$WORK/col"
unzip -q -j -o "$ZIP" $(for i in $(seq 381 400); do echo "MeshsegBenchmark-1.0/data/off/$i.off"; done) -d "$WORK/col"
make --no-print-directory render COLLECTION="$WORK/col" OUT="$WORK/out" -j2 > "$WORK/render.log"
SHARDS="$WORK/out/shards"
t1=$(date +%s)
$BIN/rdsr-train sr --config configs/sr-fourleg.toml --shards "$SHARDS" --out "$WORK/runs/sr" \
  --steps "$SR_STEPS" --resume --quiet
t2=$(date +%s)
$BIN/rdsr-train sd --config configs/sd-fourleg.toml --shards "$SHARDS" --sr "$WORK/runs/sr" \
  --out "$WORK/runs/sd-$VARIANT" --variant "$VARIANT" --steps "$SD_STEPS" --resume --quiet
t3=$(date +%s)
for m in sphere inflate; do
  [ -s "$WORK/eval/$m/samples.csv" ] || \
    $BIN/rdsr-eval --shards "$SHARDS" --split test --method $m --points 2000 --quiet --out "$WORK/eval/$m"
done
$BIN/rdsr-eval --shards "$SHARDS" --split test --method sdnet --model "$WORK/runs/sd-$VARIANT" \
  --points 2000 --quiet --out "$WORK/eval/sdnet"
t4=$(date +%s)
python3 - "$WORK" "$VARIANT" "$SR_STEPS" "$SD_STEPS" "$((t1 - t0))" "$((t2 - t1))" "$((t3 - t2))" "$((t4 - t3))" > "$RESULT" <<'PY'
import csv, datetime, os, statistics, sys
work, variant = sys.argv[1], sys.argv[2]
sr_steps, sd_steps, t_data, t_sr, t_sd, t_eval = map(int, sys.argv[3:])
cpu = next((l.split(":", 1)[1].strip() for l in open("/proc/cpuinfo") if l.startswith("model name")), "?")
print("# Four-legs at CPU scale: the learned model against the sphere and the inflation\n")
print(f"Measured {datetime.date.today()} on {os.cpu_count()} cores ({cpu}) by `tests/bench/fourleg.sh` (`make fourleg`).")
print("Princeton four-legs (PSB 381-400, 16/2/2 objects, 108 samples each); `rdsr-eval` on the 216 test samples")
print("(2000 points a surface; six-view IoU from the hard silhouettes of the meshes).")
print(f"SR-Net: `configs/sr-fourleg.toml`, {sr_steps} steps; mesh generator: `configs/sd-fourleg.toml`, variant `{variant}`,")
print(f"{sd_steps} steps. Wall clock: data {t_data / 60:.1f} min, SR-Net {t_sr / 60:.1f} min, mesh generator {t_sd / 60:.1f} min,")
print(f"evaluation {t_eval / 60:.1f} min; training together {(t_sr + t_sd) / 60:.0f} min (budget: 120).\n")
print("| method | depth error | mask IoU | normal distance, deg | Chamfer-L2 | F@1% | F@2% | six-view IoU |")
print("|---|---:|---:|---:|---:|---:|---:|---:|")
for m in ["sphere", "inflate", "sdnet"]:
    p = f"{work}/eval/{m}/samples.csv"
    if not os.path.exists(p):
        continue
    rows = list(csv.DictReader(open(p)))
    f = lambda k: statistics.fmean(float(r[k]) for r in rows if r[k] not in ("", "NaN", "nan"))
    print(f"| {m} | {f('depth_error'):.4f} | {f('mask_iou'):.3f} | {f('normal_distance_deg'):.1f} | {f('chamfer_l2'):.4f} "
          f"| {f('fscore_0.01'):.3f} | {f('fscore_0.02'):.3f} | {f('iou_mean'):.3f} |")
print("| paper, full (128x128, 800 epochs, 8 V100s) | 0.014 | | 8.7 | | | | |")
print("\nMeans over the test samples (each eval folder's report.md has medians, per-sample rows and a gallery).")
PY
cat "$RESULT"
