#!/usr/bin/env bash
# `rdsr-train fit` on one view of each of the 19 psb-sample objects, with the
# antialiased outline (the default) and with SoftRas' soft union at the
# paper's sigma, measured on the fitted geometry's hard silhouettes (the
# z-buffer of fit.obj; `tests/oracle/test_fit_mitsuba.py` checks that
# Mitsuba agrees) -> tests/bench/results/fit.md.
#
#   tests/bench/fit_psb.sh [PSB_SAMPLE_DIR] [STEPS]
#
# VIEW (default l1_v13) picks the sample of each object; SILHOUETTES the
# formulations compared (default "antialias soft-union").
set -euo pipefail
SAMPLE=${1:-../shared/data/psb-sample}
STEPS=${2:-300}
VIEW=${VIEW:-l1_v13}
SILHOUETTES=${SILHOUETTES:-antialias soft-union}
WORK=${WORK:-/tmp/rdsr-fit-psb}
BIN=target/release
RESULT=${RESULT:-tests/bench/results/fit.md}
make --no-print-directory bins
mkdir -p "$WORK"
t0=$(date +%s)
$BIN/rdsr-prep run --collection "$SAMPLE" --out "$WORK/out" --quiet
$BIN/rdsr-views run --out "$WORK/out" --quiet
$BIN/rdsr-render run --out "$WORK/out" --quiet
$BIN/rdsr-render manifest --out "$WORK/out" > /dev/null
objects=$(python3 -c "import json,sys; print(' '.join(o['object'] for o in json.load(open('$WORK/out/objects.json'))['objects']))")
for s in $SILHOUETTES; do
  for o in $objects; do
    dir="$WORK/fit-$s/$o"
    mkdir -p "$dir"
    [ -s "$dir/fit.csv" ] || $BIN/rdsr-train fit --shards "$WORK/out/shards" --key "${o}_$VIEW" --out "$dir" \
      --steps "$STEPS" --silhouette "$s" --quiet > "$dir/log.txt" 2>&1 || { cat "$dir/log.txt"; exit 1; }
  done
done
python3 - "$WORK" "$STEPS" "$VIEW" "$(( $(date +%s) - t0 ))" "$SILHOUETTES" $objects > "$RESULT" <<'PY'
import csv, datetime, os, statistics, sys
work, steps, view, secs, sils, objects = sys.argv[1], int(sys.argv[2]), sys.argv[3], int(sys.argv[4]), sys.argv[5].split(), sys.argv[6:]
cpu = next((l.split(":", 1)[1].strip() for l in open("/proc/cpuinfo") if l.startswith("model name")), "?")
rows = {s: {o: list(csv.DictReader(open(f"{work}/fit-{s}/{o}/fit.csv")))[-1] for o in objects} for s in sils}
print("# `rdsr-train fit` on the 19 psb-sample objects\n")
print(f"Measured {datetime.date.today()} on {os.cpu_count()} cores ({cpu}) by `tests/bench/fit_psb.sh` ({secs / 60:.0f} min).")
print(f"Sample `<object>_{view}` of each object, {steps} steps of Adam (lr 0.01) on the offsets of the level-4")
print("icosphere (radius 0.5), six silhouettes. IoU and pixel ratio are those of the fitted mesh's **hard**")
print("silhouettes (the z-buffer of the geometry) against the shard's `sil0..5`, six-view means; the pixel")
print("ratio is the fitted silhouettes' pixel count over the target's (1.0 = the right size).\n")
print("| object | " + " | ".join(f"IoU {s} | pixels {s}" for s in sils) + " |")
print("|---|" + "---:|---:|" * len(sils))
for o in objects:
    print(f"| {o} | " + " | ".join(f"{float(rows[s][o]['iou']):.3f} | {float(rows[s][o]['pixel_ratio']):.3f}" for s in sils) + " |")
med = lambda s, k: statistics.median(float(rows[s][o][k]) for o in objects)
print("| **median** | " + " | ".join(f"**{med(s, 'iou'):.3f}** | **{med(s, 'pixel_ratio'):.3f}**" for s in sils) + " |")
PY
cat "$RESULT"
