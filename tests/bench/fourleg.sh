#!/usr/bin/env bash
# The four-legs model end to end at CPU scale (issue 16, `make fourleg`):
# the Princeton four-legs shards (PSB 381-400, dealt 16/2/2 by the prep
# stage), SR-Net (configs/sr-fourleg.toml) and the mesh generator
# (configs/sd-fourleg.toml, variant `full`) trained for a fixed number of
# steps and fine-tuned (`--init`) with the true depth as a target
# (configs/sd-fourleg-depth.toml, FT_STEPS steps; 0 leaves it out), then
# `rdsr-eval` of the sphere, the inflation, the inflation refined, both
# stages of the learned model alone and refined on the 216 test
# samples -> tests/bench/results/fourleg.md, the refinement steps curve ->
# tests/bench/results/refine.md (and the eval folders with galleries under
# $WORK/eval), and the model shipped as models/fourleg-cpu (its README.md,
# the model card, is kept). Resumes: a finished stage is skipped, an
# interrupted training resumes from its newest checkpoint. Last, the
# ablation of the five variants at ABLATION_STEPS steps each (default 800;
# 0 skips it) on the same shards and SR-Net -> tests/bench/results/ablation.md
# (tests/bench/sd_ablation.sh).
#
#   tests/bench/fourleg.sh [PSB_ZIP]
#
# SR_STEPS, SD_STEPS, FT_STEPS, VARIANT, ABLATION_STEPS, WORK, RESULT, REFINE_RESULT and SHIP override the defaults.
# In RESULT and REFINE_RESULT, the text from a line starting
# "<!-- kept by fourleg.sh:" on is written by hand and kept.
set -euo pipefail
ZIP=${1:-../shared/data/MeshsegBenchmark-1.0.zip}
SR_STEPS=${SR_STEPS:-2000}
SD_STEPS=${SD_STEPS:-3000}
FT_STEPS=${FT_STEPS:-400}
VARIANT=${VARIANT:-full}
ABLATION_STEPS=${ABLATION_STEPS:-800}
WORK=${WORK:-/tmp/fourleg}
BIN=target/release
RESULT=${RESULT:-tests/bench/results/fourleg.md}
REFINE_RESULT=${REFINE_RESULT:-tests/bench/results/refine.md}
# Where the trained model is shipped (empty: not shipped).
SHIP=${SHIP-models/fourleg-cpu}
[ -f "$ZIP" ] || { echo "fourleg: $ZIP not found (PSB=<MeshsegBenchmark-1.0.zip>)" >&2; exit 2; }
t0=$(date +%s)
make --no-print-directory bins
mkdir -p "$WORK/col"
unzip -q -j -o "$ZIP" $(for i in $(seq 381 400); do echo "MeshsegBenchmark-1.0/data/off/$i.off"; done) -d "$WORK/col"
make --no-print-directory render COLLECTION="$WORK/col" OUT="$WORK/out" -j2 > "$WORK/render.log"
SHARDS="$WORK/out/shards"
t1=$(date +%s)
. tests/bench/fourleg_lib.sh
# Adds this invocation's wall-clock seconds of a training stage to its run
# folder (wall_seconds, one line an invocation that trained it), so that the
# report gives the wall clock of every resumption, not the run's own record
# of its steps.
wall() { if [ "$2" -gt 0 ] && [ -d "$1" ]; then echo "$2" >> "$1/wall_seconds"; fi; }
trained "$WORK/runs/sr" "$SR_STEPS" || $BIN/rdsr-train sr --config configs/sr-fourleg.toml --shards "$SHARDS" --out "$WORK/runs/sr" \
  --steps "$SR_STEPS" --resume --quiet
t2=$(date +%s)
wall "$WORK/runs/sr" $((t2 - t1))
trained "$WORK/runs/sd-$VARIANT" "$SD_STEPS" || $BIN/rdsr-train sd --config configs/sd-fourleg.toml --shards "$SHARDS" --sr "$WORK/runs/sr" \
  --out "$WORK/runs/sd-$VARIANT" --variant "$VARIANT" --steps "$SD_STEPS" --resume --quiet
t2b=$(date +%s)
wall "$WORK/runs/sd-$VARIANT" $((t2b - t2))
# The second stage: the first's weights, fine-tuned with the true depth map.
MODEL="$WORK/runs/sd-$VARIANT"
if [ "$FT_STEPS" != 0 ]; then
  MODEL="$WORK/runs/sd-$VARIANT-depth"
  trained "$MODEL" "$FT_STEPS" || $BIN/rdsr-train sd --config configs/sd-fourleg-depth.toml --shards "$SHARDS" --sr "$WORK/runs/sr" \
    --init "$WORK/runs/sd-$VARIANT" --out "$MODEL" --variant "$VARIANT" --steps "$FT_STEPS" --resume --quiet
fi
t3=$(date +%s)
[ "$FT_STEPS" = 0 ] || wall "$MODEL" $((t3 - t2b))
# The five methods on the 216 test samples: the baselines, the inflation
# refined through the front view with this SR-Net, and the learned model
# without and with its default refinement.
ev sphere --method sphere
ev inflate --method inflate
ev inflate-refine --method inflate --refine 50 --sr "$WORK/runs/sr"
ev sdnet --method sdnet --model "$MODEL" --refine 0
ev sdnet-refine --method sdnet --model "$MODEL"
if [ "$FT_STEPS" != 0 ]; then
  ev sdnet-first-stage --method sdnet --model "$WORK/runs/sd-$VARIANT" --refine 0
  ev sdnet-first-stage-refine --method sdnet --model "$WORK/runs/sd-$VARIANT"
fi
t4=$(date +%s)
# The refinement steps curve on every 4th test sample (54).
for n in 0 25 50 80 100 200; do
  c="$WORK/eval/refine-curve/$n"
  if [ ! -s "$c/samples.csv" ]; then
    s0=$(date +%s.%N)
    ev "refine-curve/$n" --method sdnet --model "$MODEL" --refine $n --every 4 --threads 2
    awk -v a="$s0" -v b="$(date +%s.%N)" 'BEGIN { print b - a }' > "$c/wall_seconds"
  fi
done
t5=$(date +%s)
# The shipped model: the mesh generator's newest checkpoint (weights and
# state, no optimiser) with its config, run record, curves and its SR-Net;
# after a second stage, the first's record (no weights) in first-stage/.
if [ -n "$SHIP" ]; then
  ship() { # ship <run> <dest>
    local step; step=$(cat "$1/checkpoints/latest")
    mkdir -p "$2/checkpoints/$step"
    cp "$1"/{config.toml,run.json,metrics.csv,loss.png} "$2/"
    cp "$1/checkpoints/$step"/{model.bpk,state.json} "$2/checkpoints/$step/"
    echo "$step" > "$2/checkpoints/latest"
  }
  rm -rf "$SHIP.tmp"
  ship "$MODEL" "$SHIP.tmp"
  ship "$WORK/runs/sr" "$SHIP.tmp/sr"
  if [ "$MODEL" != "$WORK/runs/sd-$VARIANT" ]; then
    mkdir -p "$SHIP.tmp/first-stage"
    cp "$WORK/runs/sd-$VARIANT"/{config.toml,run.json,metrics.csv,loss.png} "$SHIP.tmp/first-stage/"
  fi
  if [ -f "$SHIP/README.md" ]; then cp "$SHIP/README.md" "$SHIP.tmp/"; fi
  rm -rf "$SHIP"; mv "$SHIP.tmp" "$SHIP"
fi
if [ "$ABLATION_STEPS" != 0 ]; then
  WORK="$WORK" SKIP_DATA=1 SR_STEPS="$SR_STEPS" tests/bench/sd_ablation.sh "$ZIP" "$ABLATION_STEPS"
fi
t6=$(date +%s)
python3 - "$WORK" "$VARIANT" "$SR_STEPS" "$SD_STEPS" "$((t1 - t0))" "$((t2 - t1))" "$((t2b - t2))" "$((t4 - t3))" "$((t5 - t4))" "$REFINE_RESULT" "$((t6 - t5))" "$ABLATION_STEPS" "$RESULT" "$FT_STEPS" "$((t3 - t2b))" > "$RESULT.tmp" <<'PY'
import datetime, json, os, sys
sys.path.insert(0, "tests/bench")
from benchlib import METRICS_HEAD, cpu_model, eval_rows, metrics_cells
work, variant = sys.argv[1], sys.argv[2]
sr_steps, sd_steps, t_data, t_sr, t_sd, t_eval, t_curve = map(int, sys.argv[3:10])
refine_result = sys.argv[10]
t_ablation, ablation_steps = int(sys.argv[11]), int(sys.argv[12])
ft_steps, t_ft = int(sys.argv[14]), int(sys.argv[15])
# The wall clock of a training: the sum of every invocation's seconds that
# trained it (wall_seconds in its run folder, this one's included). A run
# from before that file existed has only its own record of its steps
# (summary.json: resumptions lose the time after their last checkpoint),
# which is said so.
def took(seconds, run=None):
    try:
        walls = [float(l) for l in open(f"{work}/runs/{run}/wall_seconds") if l.strip()]
        earlier = "" if seconds > 5 and len(walls) == 1 else f" over {len(walls)} invocations"
        return f"{sum(walls) / 60:.1f} min{earlier}"
    except (OSError, ValueError, TypeError):
        pass
    if seconds > 5:
        return f"{seconds / 60:.1f} min"
    try:
        s = json.load(open(f"{work}/runs/{run}/summary.json"))["seconds"]
        return f"{s / 60:.1f} min (an earlier invocation; the run's record of its steps, not the wall clock)"
    except (OSError, KeyError, ValueError, TypeError):
        return "done by an earlier invocation"
cpu = cpu_model()
rows = lambda folder: eval_rows(work, folder)

def line(name, rs):
    return f"| {name} | {metrics_cells(rs)} |"

HEAD = f"| method | {METRICS_HEAD} |\n|---|---:|---:|---:|---:|---:|---:|---:|"
print("# Four-legs at CPU scale: the learned model against the sphere and the inflation\n")
print(f"Measured {datetime.date.today()} on {os.cpu_count()} cores ({cpu}) by `tests/bench/fourleg.sh` (`make fourleg`).")
print("Princeton four-legs (PSB 381-400, 16/2/2 objects, 108 samples each); `rdsr-eval` on the 216 test samples")
print("(2000 points a surface; the mask and six-view IoUs from the hard silhouettes of the meshes).")
print(f"SR-Net: `configs/sr-fourleg.toml`, {sr_steps} steps; mesh generator: `configs/sd-fourleg.toml`, variant `{variant}`,")
stage2 = f", then {ft_steps} steps of `configs/sd-fourleg-depth.toml` from its weights (`--init`)" if ft_steps else ""
print(f"{sd_steps} steps{stage2}. Wall clock: data {t_data / 60:.1f} min, SR-Net {took(t_sr, 'sr')}, mesh generator {took(t_sd, f'sd-{variant}')}")
if ft_steps:
    print(f"and its second stage {took(t_ft, f'sd-{variant}-depth')}")
print(f"(training budget: 120 min), evaluation {t_eval / 60:.1f} min, refinement curve {t_curve / 60:.1f} min,")
print(f"ablation ({ablation_steps} steps a variant, `ablation.md`) {took(t_ablation) if ablation_steps else 'skipped'}.\n")
print(HEAD)
names = [("sphere", "sphere"), ("inflate", "inflate"), ("inflate + refine 50 (this SR-Net)", "inflate-refine"),
         ("sdnet, first stage only (`--refine 0`)", "sdnet-first-stage"),
         ("sdnet, first stage only + refine", "sdnet-first-stage-refine"),
         ("sdnet (`--refine 0`)", "sdnet"), ("sdnet + refine (default, 80 steps from the inflation, the network as the guide)", "sdnet-refine")]
for name, folder in names:
    rs = rows(folder)
    if rs:
        print(line(name, rs))
print("| paper, full (128x128, 800 epochs, 8 V100s) | 0.014 | | 8.7 | | | | |")
print("\nMeans over the test samples (each eval folder's report.md has medians, per-sample rows and a gallery).")
# What follows the marker line in a report is written by hand: it is kept.
MARK = "<!-- kept by fourleg.sh:"
def kept(path):
    try:
        text = open(path).read()
    except OSError:
        return ""
    i = text.find(MARK)
    return "" if i < 0 else "\n" + text[i:]
refine_kept = kept(refine_result)
with open(refine_result, "w") as f:
    print("# Test-time refinement: the metrics against the number of steps\n", file=f)
    print(f"Measured {datetime.date.today()} on {os.cpu_count()} cores ({cpu}) by `tests/bench/fourleg.sh`: the four-legs model", file=f)
    print(f"(`configs/sd-fourleg.toml`, {sd_steps} steps{stage2}) on every 4th four-legs test sample (54), `rdsr-eval --refine N`", file=f)
    print("(2 threads). Seconds are per sample, the whole evaluation included (reconstruction, refinement, metrics).\n", file=f)
    print(HEAD.replace("| method |", "| steps |").replace("six-view IoU |\n", "six-view IoU | s/sample |\n") + "---:|", file=f)
    for n in [0, 25, 50, 80, 100, 200]:
        rs = rows(f"refine-curve/{n}")
        if rs:
            sec = float(open(f"{work}/eval/refine-curve/{n}/wall_seconds").read()) / len(rs)
            print(line(str(n), rs) + f" {sec:.2f} |", file=f)
    f.write(refine_kept)
print(kept(sys.argv[13]), end="")
PY
mv "$RESULT.tmp" "$RESULT"
cat "$RESULT" "$REFINE_RESULT"
