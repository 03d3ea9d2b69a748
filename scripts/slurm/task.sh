#!/usr/bin/env bash
# One array task of scripts/slurm/build-dataset.sh (submitted by it; not run
# by hand): every stage on this task's share of the listed objects, i.e. every
# N-th object starting at SLURM_ARRAY_TASK_ID. An object that fails (a
# malformed mesh) is recorded under OUT/failed/<stage>/ and does not stop the
# others or fail the task; the summary job reports it. A stage that cannot run
# at all fails the task. On success the task leaves OUT/slurm/tasks/<I>.done.
#   task.sh OUT COLLECTION N BIN CONFIG NPR_CONFIG
set -euo pipefail
[ $# -eq 6 ] || { echo "task.sh: expected OUT COLLECTION N BIN CONFIG NPR_CONFIG, got $# arguments" >&2; exit 2; }
out=$1 collection=$2 tasks=$3 bin=$4 config=$5 npr_config=$6
i=${SLURM_ARRAY_TASK_ID:?task.sh runs as a Slurm array task (SLURM_ARRAY_TASK_ID is unset)}
threads=${SLURM_CPUS_PER_TASK:-1}
shard=(--out "$out" --shard-index "$i" --num-shards "$tasks" --threads "$threads"
  --no-summary --keep-going --quiet)

echo "task $i of $tasks (job ${SLURM_ARRAY_JOB_ID:-?}_$i on $(hostname -s), $threads threads), in $PWD"
stage() {
  local name=$1 t0=$SECONDS
  shift
  echo "== $name"
  "$@" || { echo "task $i: $name failed (exit $?)" >&2; exit 1; }
  echo "== $name: $((SECONDS - t0)) s"
}
stage prep "$bin/rdsr-prep" run --collection "$collection" --config "$config" "${shard[@]}"
stage views "$bin/rdsr-views" run --config "$config" "${shard[@]}"
stage sketches "$bin/rdsr-npr" run --config "$npr_config" "${shard[@]}"
stage render "$bin/rdsr-render" run "${shard[@]}"

mkdir -p "$out/slurm/tasks"
echo "${SLURM_ARRAY_JOB_ID:-}_$i" > "$out/slurm/tasks/$i.done.tmp"
mv "$out/slurm/tasks/$i.done.tmp" "$out/slurm/tasks/$i.done"
echo "task $i done in $SECONDS s"
