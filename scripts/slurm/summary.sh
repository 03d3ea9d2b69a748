#!/usr/bin/env bash
# The summary job of scripts/slurm/build-dataset.sh (submitted by it after the
# array, afterany; not run by hand): the four stage summaries and the shard
# manifest, as `make render` writes them. Exits non-zero when an object failed
# or was not processed (unless KEEP_GOING is 1) and when an array task did not
# finish (killed, cancelled, timed out), naming the tasks to resubmit.
#   summary.sh OUT N BIN CONFIG KEEP_GOING SUBMIT_SCRIPT
set -euo pipefail
[ $# -eq 6 ] || { echo "summary.sh: expected OUT N BIN CONFIG KEEP_GOING SUBMIT_SCRIPT, got $# arguments" >&2; exit 2; }
out=$1 tasks=$2 bin=$3 config=$4 keep_going=$5 submit=$6
keep=()
[ "$keep_going" != 1 ] || keep=(--keep-going)

rc=0
"$bin/rdsr-prep" summary --out "$out" "${keep[@]}" || rc=1
"$bin/rdsr-views" summary --out "$out" "${keep[@]}" || rc=1
"$bin/rdsr-npr" summary --out "$out" "${keep[@]}" || rc=1
"$bin/rdsr-render" manifest --out "$out" --config "$config" || rc=1
"$bin/rdsr-render" summary --out "$out" "${keep[@]}" || rc=1

unfinished=()
for ((i = 0; i < tasks; i++)); do
  [ -e "$out/slurm/tasks/$i.done" ] || unfinished+=("$i")
done
if [ ${#unfinished[@]} -gt 0 ]; then
  list=$(IFS=,; echo "${unfinished[*]}")
  echo "summary: array tasks $list of 0-$((tasks - 1)) did not finish (killed, cancelled, timed out or failed: see $out/slurm/logs);" \
    "resubmit them with: $submit --out $out --only $list" >&2
  rc=1
fi
[ "$rc" = 0 ] && echo "summary: all $tasks array tasks finished, every object done" \
  || echo "summary: FAILED (see above and $out/summary/)" >&2
exit "$rc"
