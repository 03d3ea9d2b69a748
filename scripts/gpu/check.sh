#!/usr/bin/env bash
# The GPU check (docs/gpu-check.md): on one NVIDIA GPU machine with CUDA and
# PyTorch but no Rust, from the bundle that `make gpu-bundle` built:
#
#   1. stops at once, exit 2, when there is no GPU (nvidia-smi);
#   2. trains 50 steps of the SR-Net paper preset, then 50 of the mesh
#      generator's paper preset (on that SR-Net), on wgpu, on the bundle's shards;
#   3. reconstructs the bundle's 20 sketches with models/fourleg-cpu on wgpu
#      (and on the CPU, for reference), one at a time;
#   4. times the same networks in PyTorch on the GPU (scripts/gpu/torch_bench.py,
#      the peers of tests/bench/train_bench.py and sd_bench.py) and Burn's own
#      step benchmarks (rdsr-train sr bench, sd-bench) on wgpu, then on cuda
#      when the binaries have it;
#   5. writes OUTDIR/gpu.md (the format of tests/bench/results/gpu.md),
#      OUTDIR/results.json, OUTDIR/check.log and OUTDIR/logs/.
#
# Every step runs under `timeout`, within one budget for the whole check
# (GPU_CHECK_BUDGET, default 420 s: about 7 minutes with the report); a step
# that fails or times out is recorded and the next one runs. Exit 0 when the
# report was written (whatever failed in it), 2 without a GPU, 3 without a
# usable bundle.
#
# Usage: scripts/gpu/check.sh [--cpu-dry-run] [BUNDLE] [OUTDIR]
#   BUNDLE  default target/gpu-bundle; OUTDIR default target/gpu-check
#   --cpu-dry-run  test mode for a machine without a GPU: no nvidia-smi
#                  check, backend GPU_CHECK_BACKEND (default flex), 2 steps,
#                  3 sketches, PyTorch on the CPU. Not a measurement.
# Environment: GPU_CHECK_BUDGET (s), GPU_CHECK_STEPS (50), PYTHON (python3),
#   GPU_CHECK_BUNDLED_GLIBC=1 (use the bundle's glibc even when the system's
#   would do), GPU_CHECK_SYSTEM_VULKAN=1 (the system's Vulkan loader, not the bundle's).
set -uo pipefail
ROOT=$(cd "$(dirname "$0")/../.." && pwd)
cd "$ROOT"

DRY=0
if [ "${1:-}" = "--cpu-dry-run" ]; then DRY=1; shift; fi
case "${1:-}" in -h|--help) sed -n '2,/^set -uo/p' "$0" | sed '$d; s/^# \{0,1\}//'; exit 0 ;; esac
BUNDLE=${1:-target/gpu-bundle}
OUTDIR=${2:-target/gpu-check}
BUDGET=${GPU_CHECK_BUDGET:-420}
STEPS=${GPU_CHECK_STEPS:-50}
PY=${PYTHON:-python3}
T0=$(date +%s)
DEADLINE=$((T0 + BUDGET))

mkdir -p "$OUTDIR/logs" || { echo "check.sh: cannot create $OUTDIR" >&2; exit 3; }
OUTDIR=$(cd "$OUTDIR" && pwd)
LOG=$OUTDIR/check.log
: > "$LOG"
say() { echo "[gpu-check +$(( $(date +%s) - T0 ))s] $*" | tee -a "$LOG" >&2; }

# --- 1. a GPU, or stop -----------------------------------------------------------
if [ "$DRY" = 0 ]; then
  why=""
  if ! command -v nvidia-smi >/dev/null 2>&1; then
    why="nvidia-smi is not installed"
  elif ! smi=$(timeout 30 nvidia-smi -L 2>&1); then
    why="nvidia-smi failed: $(echo "$smi" | head -3 | paste -sd' ')"
  elif ! grep -q '^GPU [0-9]' <<<"$smi"; then
    why="nvidia-smi lists no GPU: $(echo "$smi" | head -3 | paste -sd' ')"
  fi
  if [ -n "$why" ]; then
    msg="scripts/gpu/check.sh: no NVIDIA GPU on this machine ($why). Nothing was run; run this on the GPU machine (docs/gpu-check.md)."
    echo "$msg" | tee -a "$LOG" >&2
    exit 2
  fi
  say "GPU: $(echo "$smi" | head -1)"
else
  say "--cpu-dry-run: no GPU check; a test of the script, not a measurement"
  STEPS=${GPU_CHECK_STEPS:-2}
fi

# --- 2. the bundle and the environment --------------------------------------------
if [ ! -f "$BUNDLE/bin/rdsr-train.xz" ] || [ ! -f "$BUNDLE/bin/rdsr-infer.xz" ] || [ ! -f "$BUNDLE/shards/manifest.json" ]; then
  say "no bundle at $BUNDLE (bin/rdsr-train.xz, bin/rdsr-infer.xz, shards/): build it with \`make gpu-bundle\` and carry it"
  exit 3
fi
BUNDLE=$(cd "$BUNDLE" && pwd)
# The work folder (the binaries, the runs' checkpoints, the meshes) in the
# tree's target/ (a /tmp mounted noexec would refuse the binaries), else $TMPDIR.
mkdir -p "$ROOT/target" 2>/dev/null
WORK=$(mktemp -d "$ROOT/target/gpu-check-work.XXXXXX" 2>/dev/null || mktemp -d "${TMPDIR:-/tmp}/rdsr-gpu-check.XXXXXX")
SMI_PID=""
trap '[ -n "$SMI_PID" ] && kill "$SMI_PID" 2>/dev/null; rm -rf "$WORK"' EXIT
say "bundle $BUNDLE ($(sed -n 2p "$BUNDLE/BUNDLE.txt" 2>/dev/null)); work folder $WORK; budget ${BUDGET}s"
mkdir -p "$WORK/bin"
for b in rdsr-train rdsr-infer; do
  if command -v xz >/dev/null 2>&1; then
    xz -dc "$BUNDLE/bin/$b.xz" > "$WORK/bin/$b"
  else
    "$PY" -c 'import lzma, shutil, sys; shutil.copyfileobj(lzma.open(sys.argv[1]), open(sys.argv[2], "wb"))' \
      "$BUNDLE/bin/$b.xz" "$WORK/bin/$b"
  fi
  chmod +x "$WORK/bin/$b"
done
if ! (cd "$WORK/bin" && sha256sum -c --quiet "$BUNDLE/bin/SHA256SUMS") >> "$LOG" 2>&1; then
  say "the unpacked binaries do not match bin/SHA256SUMS: the bundle is damaged"
  exit 3
fi

# glibc: the binaries need the version in glibc/NEEDS; an older system's is
# replaced by the bundle's loader and libraries for our processes alone.
need=$(cat "$BUNDLE/glibc/NEEDS" 2>/dev/null || echo 0)
have=$(getconf GNU_LIBC_VERSION 2>/dev/null | awk '{print $2}')
RUN=()
GLIBC_MODE=system
if [ "${GPU_CHECK_BUNDLED_GLIBC:-0}" = 1 ] || [ "$(printf '%s\n%s\n' "$need" "${have:-0}" | sort -V | head -1)" != "$need" ]; then
  RUN=("$BUNDLE/glibc/ld-linux-x86-64.so.2" --library-path "$BUNDLE/glibc:$BUNDLE/lib:${LD_LIBRARY_PATH:-}")
  GLIBC_MODE=bundled
  say "glibc ${have:-unknown} here, the binaries need $need: running them with the bundle's glibc"
else
  say "glibc $have (the binaries need $need)"
fi
TRAIN=(${RUN[@]+"${RUN[@]}"} "$WORK/bin/rdsr-train")
INFER=(${RUN[@]+"${RUN[@]}"} "$WORK/bin/rdsr-infer")

# Vulkan: the bundle's loader (libvulkan1) and GL dispatch (libglvnd0, which
# NVIDIA's Vulkan driver libGLX_nvidia links to); the driver's ICD manifest.
if [ "${GPU_CHECK_SYSTEM_VULKAN:-0}" != 1 ]; then
  export LD_LIBRARY_PATH="$BUNDLE/lib${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"
  say "Vulkan loader: the bundle's ($(paste -sd';' "$BUNDLE/lib/VERSIONS" 2>/dev/null))"
fi
icds=$(ls /etc/vulkan/icd.d/*.json /usr/share/vulkan/icd.d/*.json /usr/local/share/vulkan/icd.d/*.json \
          /etc/glvnd/icd.d/*.json 2>/dev/null | paste -sd' ')
say "Vulkan ICD manifests here: ${icds:-none}"
ICD_NOTE=""
if [ -n "${VK_ICD_FILENAMES:-}${VK_DRIVER_FILES:-}" ]; then
  ICD_NOTE="given: ${VK_ICD_FILENAMES:-$VK_DRIVER_FILES}"
else
  nv=$(ls /etc/vulkan/icd.d/nvidia*.json /usr/share/vulkan/icd.d/nvidia*.json /usr/local/share/vulkan/icd.d/nvidia*.json 2>/dev/null | head -1)
  if [ -z "$nv" ] && ldconfig -p 2>/dev/null | grep -q 'libGLX_nvidia.so.0'; then
    # The driver's Vulkan library is there but not its manifest (a container
    # made without it): the manifest the driver installs, written here.
    nv=$WORK/nvidia_icd.json
    printf '{\n  "file_format_version": "1.0.0",\n  "ICD": {"library_path": "libGLX_nvidia.so.0", "api_version": "1.3.0"}\n}\n' > "$nv"
    ICD_NOTE="written by check.sh for libGLX_nvidia.so.0 (no manifest on the machine)"
  fi
  if [ -n "$nv" ]; then
    export VK_ICD_FILENAMES=$nv VK_DRIVER_FILES=$nv
    ICD_NOTE="${ICD_NOTE:-$nv}"
    lib=$(grep -o '"library_path"[^,}]*' "$nv" | sed 's/.*: *"\(.*\)"/\1/')
    if [[ $lib == /* ]] && [ ! -e "$lib" ]; then ICD_NOTE="$ICD_NOTE; its library $lib is missing"; 
    elif [[ $lib != /* ]] && ! ldconfig -p 2>/dev/null | grep -q "$lib"; then ICD_NOTE="$ICD_NOTE; its library $lib is not in ldconfig's cache"; fi
  else
    ICD_NOTE="none for NVIDIA (no nvidia*.json, no libGLX_nvidia.so.0: a container without the driver's 'graphics' capability?): wgpu will find no NVIDIA adapter"
  fi
fi
say "Vulkan ICD: $ICD_NOTE"

# CUDA for the cuda backend (when built in): libcuda from the driver, NVRTC
# and the CUDA headers from a toolkit or from PyTorch's nvidia-* wheels.
BACKENDS=$("${TRAIN[@]}" sr -h 2>/dev/null | grep -o 'possible values: [a-z, ]*' | head -1 | sed 's/possible values: //')
say "backends of the binaries: ${BACKENDS:-unknown (rdsr-train does not start: see logs/)}"
"${TRAIN[@]}" sr --help > "$OUTDIR/logs/rdsr-train-help.log" 2>&1 || say "rdsr-train --help failed: $(tail -3 "$OUTDIR/logs/rdsr-train-help.log" | paste -sd' ')"
CUDA_TRAIN=()
CUDA_INFER=()
CUDA_NOTE="not built in"
if [[ ",${BACKENDS// /}," == *,cuda,* ]]; then
  sp=$("$PY" -c 'import sys, site; print(" ".join(site.getsitepackages() + [site.getusersitepackages()]))' 2>/dev/null)
  nvrtc=""
  for d in ${CUDA_PATH:+$CUDA_PATH/lib64} /usr/local/cuda/lib64 /usr/local/cuda/targets/x86_64-linux/lib; do
    f=$(ls "$d"/libnvrtc.so.[0-9]* 2>/dev/null | grep -v builtins | head -1); [ -n "$f" ] && { nvrtc=$f; break; }
  done
  [ -z "$nvrtc" ] && nvrtc=$(ldconfig -p 2>/dev/null | awk '/libnvrtc\.so\.[0-9]+ /{print $NF; exit}')
  if [ -z "$nvrtc" ]; then
    for s in $sp; do
      f=$(ls "$s"/nvidia/cuda_nvrtc/lib/libnvrtc.so.[0-9]* "$s"/nvidia/cu*/lib/libnvrtc.so.[0-9]* "$s"/torch/lib/libnvrtc*.so* 2>/dev/null | grep -v builtins | head -1)
      [ -n "$f" ] && { nvrtc=$f; break; }
    done
  fi
  mkdir -p "$WORK/cudalib"
  if [ -n "$nvrtc" ]; then
    # cudarc looks for libnvrtc.so.12 and also for the plain libnvrtc.so, which
    # here names whatever version was found.
    ln -sf "$nvrtc" "$WORK/cudalib/libnvrtc.so"
    CUDA_LD="$WORK/cudalib:$(dirname "$nvrtc")"
  else
    CUDA_LD="$WORK/cudalib"
  fi
  cuda_path=${CUDA_PATH:-}
  if [ -z "$cuda_path" ]; then
    for d in /usr/local/cuda /opt/cuda; do [ -d "$d/include" ] && { cuda_path=$d; break; }; done
  fi
  if [ -z "$cuda_path" ]; then
    # The headers of PyTorch's nvidia-* wheels, merged into one include folder.
    for s in $sp; do
      for inc in "$s"/nvidia/*/include; do
        [ -d "$inc" ] && { mkdir -p "$WORK/cuda/include"; cp -rsn "$inc"/. "$WORK/cuda/include/" 2>/dev/null; }
      done
    done
    [ -d "$WORK/cuda/include" ] && cuda_path=$WORK/cuda
  fi
  # (The bundle's loader takes its search path from --library-path, not LD_LIBRARY_PATH.)
  if [ "$GLIBC_MODE" = bundled ]; then
    cuda_run=(env ${cuda_path:+"CUDA_PATH=$cuda_path"} "$BUNDLE/glibc/ld-linux-x86-64.so.2" --library-path "$BUNDLE/glibc:$CUDA_LD:$LD_LIBRARY_PATH")
  else
    cuda_run=(env "LD_LIBRARY_PATH=$CUDA_LD:$LD_LIBRARY_PATH" ${cuda_path:+"CUDA_PATH=$cuda_path"} ${RUN[@]+"${RUN[@]}"})
  fi
  CUDA_TRAIN=("${cuda_run[@]}" "$WORK/bin/rdsr-train")
  CUDA_INFER=("${cuda_run[@]}" "$WORK/bin/rdsr-infer")
  CUDA_NOTE="NVRTC ${nvrtc:-not found}; CUDA headers ${cuda_path:-not found}$( [ -n "$cuda_path" ] && [ ! -e "$cuda_path/include/cuda_fp16.h" ] && echo ' (no cuda_fp16.h there)')"
fi
say "cuda backend: $CUDA_NOTE"

# --- 3. the machine ----------------------------------------------------------------
{
  echo "date: $(date -u '+%Y-%m-%d %H:%M UTC')"
  echo "tree commit: $(git -C "$ROOT" rev-parse HEAD 2>/dev/null || echo 'no git')$(git -C "$ROOT" status --porcelain --untracked-files=no 2>/dev/null | grep -q . && echo ' (changed)')"
  echo "bundle: $(sed -n '2,3p' "$BUNDLE/BUNDLE.txt" 2>/dev/null | paste -sd';')"
  echo "gpu: $(timeout 30 nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv,noheader 2>/dev/null | head -1)"
  echo "cuda (driver): $(timeout 30 nvidia-smi 2>/dev/null | grep -o 'CUDA Version: [0-9.]*' | head -1 | awk '{print $3}')"
  echo "cpu: $(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ //')"
  echo "memory: $(awk '/MemTotal/{printf "%.1f GiB", $2/1048576}' /proc/meminfo)"
  echo "os: $(. /etc/os-release 2>/dev/null; echo "${PRETTY_NAME:-unknown}"), kernel $(uname -r), glibc ${have:-unknown}"
  echo "python: $("$PY" -c 'import sys; print(sys.version.split()[0])' 2>/dev/null || echo "no $PY")"
  echo "torch: $(timeout 60 "$PY" -c 'import torch; print(torch.__version__, "cuda", torch.version.cuda, "available", torch.cuda.is_available())' 2>/dev/null || echo 'not importable')"
  echo "vulkan icd: $ICD_NOTE"
  echo "cuda backend: $CUDA_NOTE"
  echo "glibc runner: $GLIBC_MODE${RUN[0]:+ (through ${RUN[0]})}"
  echo "dry run: $DRY"
} > "$OUTDIR/machine.txt"
sed 's/^/  /' "$OUTDIR/machine.txt" | tee -a "$LOG" >&2
timeout 30 nvidia-smi > "$OUTDIR/logs/nvidia-smi.txt" 2>&1

# GPU use, every half second, for the report.
if [ "$DRY" = 0 ]; then
  nvidia-smi --query-gpu=timestamp,utilization.gpu,memory.used --format=csv,noheader,nounits -lms 500 \
    > "$OUTDIR/logs/nvidia-smi-samples.csv" 2>/dev/null &
  SMI_PID=$!
fi

# --- 4. the steps -----------------------------------------------------------------
STEPS_TSV=$OUTDIR/steps.tsv
printf 'step\tstatus\trc\tseconds\tstart\tend\tcommand\n' > "$STEPS_TSV"
now_ts() { date '+%Y/%m/%d %H:%M:%S.%3N'; }
# run_step NAME MAX_SECONDS STDOUT_FILE|- COMMAND...: at most MAX_SECONDS and
# what is left of the budget (less 10 s for the kill); stdout to the file
# (or the log), stderr to logs/NAME.log.
run_step() {
  local name=$1 max=$2 out=$3; shift 3
  local log=$OUTDIR/logs/$name.log left status rc t1 t2 s1 s2
  left=$((DEADLINE - $(date +%s) - 10))
  if [ "$left" -lt 20 ]; then
    say "skip $name: the budget is spent"
    printf '%s\tskipped\t-\t0\t-\t-\t%s\n' "$name" "$*" >> "$STEPS_TSV"
    return 99
  fi
  [ "$max" -gt "$left" ] && max=$left
  say "$name (at most ${max}s): $*"
  echo "\$ $*" > "$log"
  t1=$(now_ts); s1=$(date +%s.%N)
  if [ "$out" = - ]; then
    timeout -k 10 "$max" "$@" >> "$log" 2>&1; rc=$?
  else
    timeout -k 10 "$max" "$@" > "$out" 2>> "$log"; rc=$?
  fi
  t2=$(now_ts); s2=$(date +%s.%N)
  case $rc in 0) status=ok ;; 124|137) status=timeout ;; *) status=failed ;; esac
  printf '%s\t%s\t%s\t%.1f\t%s\t%s\t%s\n' "$name" "$status" "$rc" "$(awk -v a="$s1" -v b="$s2" 'BEGIN{print b-a}')" "$t1" "$t2" "$*" >> "$STEPS_TSV"
  if [ "$status" = ok ]; then say "$name: ok"; else say "$name: $status (exit $rc): $(tail -2 "$log" | paste -sd' ' | cut -c1-300)"; fi
  return "$rc"
}

if [ "$DRY" = 1 ]; then
  BK=${GPU_CHECK_BACKEND:-flex}; TDEV=cpu
  SKETCHES=$(ls "$BUNDLE"/sketches/*.png | head -3)
  BENCH_STEPS=1; INF_RUNS=2; TORCH_STEPS=1
else
  BK=wgpu; TDEV=cuda
  SKETCHES=$(ls "$BUNDLE"/sketches/*.png)
  BENCH_STEPS=10; INF_RUNS=20; TORCH_STEPS=10
fi
R=$WORK/runs
mkdir -p "$R" "$OUTDIR/runs"
keep_run() { # the run's small files into OUTDIR/runs/NAME (no checkpoints)
  local d=$R/$1
  [ -d "$d" ] || return 0
  mkdir -p "$OUTDIR/runs/$1"
  for f in metrics.csv metrics.json steps.csv summary.json run.json config.toml loss.png; do
    [ -f "$d/$f" ] && cp "$d/$f" "$OUTDIR/runs/$1/"
  done
}

# 4a. SR-Net, paper preset, on wgpu.
run_step "sr-train-$BK" 150 - "${TRAIN[@]}" sr --config "$BUNDLE/configs/sr-paper-check.toml" --shards "$BUNDLE/shards" \
  --out "$R/sr-$BK" --steps "$STEPS" --backend "$BK"
keep_run "sr-$BK"
SR_RUN=$R/sr-$BK
if [ ! -e "$SR_RUN/checkpoints/latest" ]; then
  # The mesh generator needs a trained SR-Net of the paper's widths: one step on the CPU.
  run_step sr-train-flex-for-sd 120 - "${TRAIN[@]}" sr --config "$BUNDLE/configs/sr-paper-check.toml" --shards "$BUNDLE/shards" \
    --out "$R/sr-flex" --steps 1 --backend flex
  SR_RUN=$R/sr-flex
fi

# 4b. The mesh generator, paper preset, on wgpu, with that SR-Net frozen.
run_step "sd-train-$BK" 200 - "${TRAIN[@]}" sd --config "$BUNDLE/configs/sd-paper-check.toml" --shards "$BUNDLE/shards" \
  --sr "$SR_RUN" --out "$R/sd-$BK" --steps "$STEPS" --backend "$BK"
keep_run "sd-$BK"

# 4c. 20 sketches to meshes, one at a time (--threads 1: per-sketch times).
# shellcheck disable=SC2086
run_step "infer-$BK" 60 - "${INFER[@]}" --model models/fourleg-cpu --backend "$BK" --refine 0 --threads 1 \
  --out "$WORK/meshes-$BK" $SKETCHES
# shellcheck disable=SC2086
[ "$BK" != flex ] && run_step infer-flex 60 - "${INFER[@]}" --model models/fourleg-cpu --backend flex --refine 0 --threads 1 \
  --out "$WORK/meshes-flex" $SKETCHES
mkdir -p "$OUTDIR/meshes"
ls "$WORK/meshes-$BK"/*.obj 2>/dev/null | head -2 | xargs -r cp -t "$OUTDIR/meshes/"

# 4d. PyTorch on the same GPU.
run_step torch-sr 120 "$OUTDIR/torch-sr.json" "$PY" scripts/gpu/torch_bench.py sr --device "$TDEV" \
  --steps "$TORCH_STEPS" --inference-runs "$INF_RUNS"
run_step torch-sd 120 "$OUTDIR/torch-sd.json" "$PY" scripts/gpu/torch_bench.py sd --device "$TDEV" \
  --steps "$TORCH_STEPS" --config "$BUNDLE/torch/sd-paper.json" --sr-config "$BUNDLE/torch/sr-paper.json" \
  --template "$BUNDLE/torch/template.obj"

# 4e. Burn's step benchmarks (the same synthetic batches as the PyTorch peers).
run_step "sr-bench-$BK" 120 "$OUTDIR/sr-bench-$BK.json" "${TRAIN[@]}" sr bench --backend "$BK" --batch 16 \
  --steps "$BENCH_STEPS" --perceptual-steps "$BENCH_STEPS" --inference-runs "$INF_RUNS"
run_step "sd-bench-$BK" 120 "$OUTDIR/sd-bench-$BK.json" "${TRAIN[@]}" sd-bench --config configs/sd-paper.toml \
  --sr-config configs/sr-paper.toml --batch 12 --steps "$BENCH_STEPS" --backend "$BK"

# 4f. The whole learned path on 5 sketches: the network, then its 80 default
# refinement steps (on the CPU).
# shellcheck disable=SC2086
run_step "infer-$BK-refine" 60 - "${INFER[@]}" --model models/fourleg-cpu --backend "$BK" --threads 1 \
  --out "$WORK/meshes-$BK-refine" $(echo $SKETCHES | tr ' ' '\n' | head -5)

# 4g. The cuda backend, when built in.
if [ "$DRY" = 0 ] && [[ ",${BACKENDS// /}," == *,cuda,* ]]; then
  run_step sr-bench-cuda 90 "$OUTDIR/sr-bench-cuda.json" "${CUDA_TRAIN[@]}" sr bench \
    --backend cuda --batch 16 --steps "$BENCH_STEPS" --perceptual-steps "$BENCH_STEPS" --inference-runs "$INF_RUNS"
  # shellcheck disable=SC2086
  run_step infer-cuda 60 - "${CUDA_INFER[@]}" --model models/fourleg-cpu \
    --backend cuda --refine 0 --threads 1 --out "$WORK/meshes-cuda" $SKETCHES
  run_step sd-bench-cuda 90 "$OUTDIR/sd-bench-cuda.json" "${CUDA_TRAIN[@]}" sd-bench \
    --config configs/sd-paper.toml --sr-config configs/sr-paper.toml --batch 12 --steps "$BENCH_STEPS" --backend cuda
  run_step sr-train-cuda 120 - "${CUDA_TRAIN[@]}" sr \
    --config "$BUNDLE/configs/sr-paper-check.toml" --shards "$BUNDLE/shards" --out "$R/sr-cuda" --steps "$STEPS" --backend cuda
  keep_run sr-cuda
fi

# --- 5. the report ------------------------------------------------------------------
[ -n "$SMI_PID" ] && kill "$SMI_PID" 2>/dev/null
SMI_PID=""
say "writing $OUTDIR/gpu.md"
if ! timeout 60 "$PY" scripts/gpu/report.py "$OUTDIR" "$BUNDLE" "$WORK" > "$OUTDIR/logs/report.log" 2>&1; then
  say "report.py failed: $(tail -5 "$OUTDIR/logs/report.log" | paste -sd' ')"
  python_failed=1
fi
say "done in $(( $(date +%s) - T0 ))s: $(awk -F'\t' 'NR>1{print $1 "=" $2}' "$STEPS_TSV" | paste -sd' ')"
[ -f "$OUTDIR/gpu.md" ] && cat "$OUTDIR/gpu.md"
exit "${python_failed:-0}"
