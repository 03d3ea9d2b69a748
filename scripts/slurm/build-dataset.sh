#!/usr/bin/env bash
# Submits a whole dataset build (prep, views, sketches, render) to Slurm as
# one job array plus one dependent summary job; see docs/slurm.md.
#
#   scripts/slurm/build-dataset.sh --collection psb.zip --out /scratch/psb --tasks 32 \
#       [--partition cpu] [--time 02:00:00] [-- more sbatch options]
#   scripts/slurm/build-dataset.sh --out /scratch/psb --only 7,12   # resubmit tasks 7 and 12
set -euo pipefail

repo=$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)
here="$repo/scripts/slurm"
prog=${0##*/}

usage() {
  cat <<EOF
Usage: $prog --collection PATH --out DIR --tasks N [options] [-- SBATCH_OPTIONS...]
       $prog --out DIR --only INDICES [options] [-- SBATCH_OPTIONS...]

Submits one Slurm job array of N tasks (task I runs every stage on every
N-th listed object starting at I) and one summary job after it (the four
stage summaries and the shard manifest). Lists the collection first, here.
Prints the job ids.

  --collection PATH   the collection (zip or folder), as make's COLLECTION. It is
                      recorded in the outputs as written here; a relative path is
                      taken from the current folder, the jobs' working folder
  --out DIR           output folder, on a file system every node sees
  --tasks N           array size = number of shards of the objects (1 or more)
  --bin DIR           the rdsr binaries (default: $repo/target/release)
  --config FILE       prep and views configuration (default: configs/prep.toml)
  --npr-config FILE   sketch configuration (default: configs/npr.toml)
  --cpus-per-task C   CPUs (and worker threads) of each array task (default: 1)
  --max-running K     at most K array tasks at once (sbatch --array=...%K)
  --partition P       sbatch --partition for both jobs
  --time T            sbatch --time for each array task and the summary job
  --keep-going        the summary job exits 0 even when objects failed
                      (they are still reported in OUT/summary/<stage>.json)
  --only INDICES      resubmit only these array tasks of the build recorded in
                      OUT/slurm/build.env (e.g. 3 or 0,4-6), with a new summary
                      job after them; the collection, tasks, configurations,
                      binaries and working folder are the recorded ones
  --dry-run           print the sbatch commands instead of submitting
  -h, --help          this help
  -- SBATCH_OPTIONS   passed to both sbatch calls (e.g. --account=proj --qos=short)
EOF
}

die() { echo "$prog: $*" >&2; exit 2; }

collection='' out='' tasks='' bin='' config='' npr_config='' cpus='' max_running='' partition='' time_limit=''
keep_going=0 only='' dry_run=0
extra=()
need_arg() { if [ $# -lt 2 ] || [ -z "$2" ]; then die "$1 needs a value (see --help)"; fi; }
while [ $# -gt 0 ]; do
  case $1 in
    --collection) need_arg "$@"; collection=$2; shift 2 ;;
    --out) need_arg "$@"; out=$2; shift 2 ;;
    --tasks) need_arg "$@"; tasks=$2; shift 2 ;;
    --bin) need_arg "$@"; bin=$2; shift 2 ;;
    --config) need_arg "$@"; config=$2; shift 2 ;;
    --npr-config) need_arg "$@"; npr_config=$2; shift 2 ;;
    --cpus-per-task) need_arg "$@"; cpus=$2; shift 2 ;;
    --max-running) need_arg "$@"; max_running=$2; shift 2 ;;
    --partition) need_arg "$@"; partition=$2; shift 2 ;;
    --time) need_arg "$@"; time_limit=$2; shift 2 ;;
    --only) need_arg "$@"; only=$2; shift 2 ;;
    --keep-going) keep_going=1; shift ;;
    --dry-run) dry_run=1; shift ;;
    -h|--help) usage; exit 0 ;;
    --) shift; extra=("$@"); break ;;
    *) echo "$prog: unknown argument '$1'" >&2; usage >&2; exit 2 ;;
  esac
done

is_count() { [[ $1 =~ ^[1-9][0-9]*$ ]]; }
abs() { realpath -m -- "$1"; }

[ -n "$out" ] || die "--out DIR is required"
out=$(abs "$out")
state="$out/slurm/build.env"

if [ -n "$only" ]; then
  # Resubmission: everything that decides the outputs comes from the record
  # of the first submission, so that the resubmitted tasks produce the same
  # bytes as the killed ones would have.
  [ -f "$state" ] || die "--only: no $state (submit the whole build first, without --only)"
  rec_collection='' rec_tasks='' rec_bin='' rec_config='' rec_npr_config='' rec_cpus='' rec_workdir=''
  while IFS='=' read -r key value; do
    case $key in
      collection) rec_collection=$value ;; tasks) rec_tasks=$value ;; bin) rec_bin=$value ;;
      config) rec_config=$value ;; npr_config) rec_npr_config=$value ;;
      cpus_per_task) rec_cpus=$value ;; workdir) rec_workdir=$value ;;
    esac
  done < "$state"
  if [ -z "$rec_collection" ] || [ -z "$rec_tasks" ] || [ -z "$rec_workdir" ]; then
    die "--only: $state is incomplete (collection, tasks and workdir are needed)"
  fi
  check_same() { # option, given, recorded
    [ -z "$2" ] || [ "$2" = "$3" ] \
      || die "--only: $1 $2 differs from the recorded $3 ($state); a resubmission must match the build it completes"
  }
  check_same --collection "$collection" "$rec_collection"
  check_same --tasks "$tasks" "$rec_tasks"
  check_same --bin "${bin:+$(abs "$bin")}" "$rec_bin"
  check_same --config "${config:+$(abs "$config")}" "$rec_config"
  check_same --npr-config "${npr_config:+$(abs "$npr_config")}" "$rec_npr_config"
  collection=$rec_collection tasks=$rec_tasks bin=$rec_bin config=$rec_config
  npr_config=$rec_npr_config workdir=$rec_workdir
  cpus=${cpus:-$rec_cpus}
else
  [ -n "$collection" ] || die "--collection PATH is required (or --only to resubmit tasks of an earlier build)"
  [ -n "$tasks" ] || die "--tasks N is required"
  workdir=$PWD
  bin=$(abs "${bin:-$repo/target/release}")
  config=$(abs "${config:-$repo/configs/prep.toml}")
  npr_config=$(abs "${npr_config:-$repo/configs/npr.toml}")
fi
cpus=${cpus:-1}

is_count "$tasks" || die "--tasks must be a whole number of 1 or more, not '$tasks'"
is_count "$cpus" || die "--cpus-per-task must be a whole number of 1 or more, not '$cpus'"
[ -z "$max_running" ] || is_count "$max_running" || die "--max-running must be a whole number of 1 or more, not '$max_running'"
(cd "$workdir" && [ -e "$collection" ]) || die "--collection: '$collection' does not exist (from $workdir)"
for f in "$config" "$npr_config"; do [ -f "$f" ] || die "configuration file $f does not exist"; done
for b in rdsr-prep rdsr-views rdsr-npr rdsr-render; do
  [ -x "$bin/$b" ] || die "no executable $bin/$b (run 'make bins', or pass --bin DIR)"
done

# The array: all tasks, or the given ones (each below N).
if [ -n "$only" ]; then
  [[ $only =~ ^[0-9]+(-[0-9]+)?(,[0-9]+(-[0-9]+)?)*$ ]] \
    || die "--only: '$only' is not a list of indices and ranges like 3 or 0,4-6"
  indices=()
  IFS=, read -ra parts <<< "$only"
  for p in "${parts[@]}"; do
    lo=$((10#${p%-*})) hi=$((10#${p#*-}))
    [ "$lo" -le "$hi" ] || die "--only: range $p is backwards"
    [ "$hi" -lt "$tasks" ] || die "--only: index $hi is not a task of this build (tasks 0-$((tasks - 1)))"
    for ((i = lo; i <= hi; i++)); do indices+=("$i"); done
  done
  array=$only
else
  indices=()
  for ((i = 0; i < tasks; i++)); do indices+=("$i"); done
  array="0-$((tasks - 1))"
fi
[ -z "$max_running" ] || array="$array%$max_running"

common=(--chdir="$workdir")
[ -z "$partition" ] || common+=(--partition="$partition")
[ -z "$time_limit" ] || common+=(--time="$time_limit")
common+=("${extra[@]}")
logs="$out/slurm/logs"
array_cmd=(sbatch --parsable "${common[@]}" --job-name=rdsr-build --array="$array"
  --cpus-per-task="$cpus" --output="$logs/%A_%a.out"
  "$here/task.sh" "$out" "$collection" "$tasks" "$bin" "$config" "$npr_config")
summary_cmd=(sbatch --parsable "${common[@]}" --job-name=rdsr-summary --cpus-per-task=1
  --output="$logs/summary-%j.out"
  "$here/summary.sh" "$out" "$tasks" "$bin" "$config" "$keep_going" "$here/build-dataset.sh")

if [ "$dry_run" = 1 ]; then
  [ -n "$only" ] || echo "(cd $(printf %q "$workdir") && $(printf %q "$bin/rdsr-prep") list --collection $(printf %q "$collection") --out $(printf %q "$out") --config $(printf %q "$config"))"
  printf '%q ' "${array_cmd[@]}"; echo
  printf '%q ' "${summary_cmd[@]:0:2}" "--dependency=afterany:ARRAY_JOB" "${summary_cmd[@]:2}"; echo
  exit 0
fi

command -v sbatch >/dev/null || die "sbatch is not on PATH (run this on a Slurm login node)"
mkdir -p "$logs" "$out/slurm/tasks"

if [ -z "$only" ]; then
  # The listing fixes the objects, their order (hence each task's share) and
  # the split; it runs once, here, before any task starts.
  (cd "$workdir" && "$bin/rdsr-prep" list --collection "$collection" --out "$out" --config "$config") \
    || die "rdsr-prep list failed for '$collection' (nothing submitted)"
  rm -f "$out/slurm/tasks/"*.done
  printf '%s\n' "collection=$collection" "tasks=$tasks" "bin=$bin" "config=$config" \
    "npr_config=$npr_config" "cpus_per_task=$cpus" "workdir=$workdir" > "$state.tmp"
  mv "$state.tmp" "$state"
else
  for i in "${indices[@]}"; do rm -f "$out/slurm/tasks/$i.done"; done
fi

array_job=$("${array_cmd[@]}") || die "sbatch of the array failed (nothing submitted)"
array_job=${array_job%%;*}
# afterany, not afterok: the summary job also runs when a task was killed or
# failed, and then fails itself, naming the unfinished tasks and objects
# (an afterok dependency would leave it pending for ever). Objects that fail
# on their own (a malformed mesh) do not fail their task (--keep-going):
# they fail the summary job, like `make render`.
summary_job=$("${summary_cmd[@]:0:2}" --dependency=afterany:"$array_job" "${summary_cmd[@]:2}") || {
  echo "$prog: sbatch of the summary job failed; the array job $array_job is submitted" >&2
  exit 1
}
summary_job=${summary_job%%;*}
echo "$(date -u +%FT%TZ) array_job=$array_job array=$array summary_job=$summary_job" >> "$out/slurm/jobs.log"

echo "array_job=$array_job"
echo "summary_job=$summary_job"
echo "$prog: array job $array_job (tasks $array of $tasks), summary job $summary_job after it; logs in $logs" >&2
