#!/usr/bin/env bash
# make test-slurm: scripts/slurm/build-dataset.sh on a real one-node Slurm
# (slurmctld, slurmd and munged started here, as local processes, from a
# configuration in a temporary folder), against a single-process
# `make render` of data/example. Scenarios:
#   happy      3 array tasks; every output byte-identical to make's
#   malformed  one object's mesh truncated: it is reported by every stage's
#              summary, the other 14 objects' outputs are byte-identical to
#              make's, the array tasks complete and the summary job FAILS
#   killed     array task 1 cancelled midway (scancel), the summary job
#              FAILS naming it, `--only 1` resubmits it, and then every
#              output is byte-identical to make's
# Installs slurm-wlm and munge with apt-get when they are missing. Every
# daemon is stopped by its process id on exit, whatever the outcome.
# RDSR_SLURM_KEEP=1 keeps the temporary folder (logs, outputs).
set -euo pipefail
repo=$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)
cd "$repo"
bin="$repo/target/release"
build="$repo/scripts/slurm/build-dataset.sh"

now() { date +%s.%N; }
since() { awk -v a="$1" -v b="$(now)" 'BEGIN { printf "%.1f", b - a }'; }
log() { echo "test-slurm: $*"; }
fail() { echo "test-slurm: FAIL: $*" >&2; exit 1; }
t_total=$(now)
timings=()

for b in rdsr-prep rdsr-views rdsr-npr rdsr-render; do
  [ -x "$bin/$b" ] || fail "no $bin/$b (run make bins)"
done
# slurmd runs the jobs as their submitter; the configuration below makes
# root both (SlurmUser, SlurmdUser), as on a CI machine.
[ "$(id -u)" = 0 ] || fail "needs root: it starts slurmd, which runs the jobs, as root"

# --- Slurm and munge ----------------------------------------------------------
need=()
for c in slurmctld slurmd sbatch scontrol sinfo squeue scancel; do command -v "$c" >/dev/null || need=(slurm-wlm); done
command -v munged >/dev/null || need+=(munge)
if [ ${#need[@]} -gt 0 ]; then
  log "installing ${need[*]}"
  t=$(now)
  # The packages' scripts would start the system's munged/slurmd: forbid
  # that for this install (policy-rc.d 101) unless a policy is already set.
  policy=
  if [ ! -e /usr/sbin/policy-rc.d ]; then
    policy=/usr/sbin/policy-rc.d
    printf '#!/bin/sh\nexit 101\n' > "$policy" && chmod +x "$policy"
  fi
  export DEBIAN_FRONTEND=noninteractive
  ok=1
  { apt-get update -qq && apt-get install -y -qq --no-install-recommends slurm-wlm munge; } || ok=0
  [ -z "$policy" ] || rm -f "$policy"
  [ "$ok" = 1 ] || fail "apt-get install slurm-wlm munge failed"
  timings+=("apt-get install $(since "$t") s")
fi
log "$(slurmctld -V), $(munged -V 2>&1 | head -n 1)"

# --- the temporary cluster ----------------------------------------------------
T=$(mktemp -d /tmp/rdsr-slurm.XXXXXX)
chmod 755 "$T" # munged wants every folder above its socket searchable
mkdir -p "$T"/{etc,state,spool,log,run,munge}
chmod 755 "$T/munge"
pids=() # daemons, in start order
jobs_marker="RDSR_SLURM_TEST_JOBS=$T"   # in the environment of every job we submit
daemon_marker="RDSR_SLURM_TEST_DAEMON=$T" # and of every daemon (and its slurmstepds)
cluster_up=0

dump_logs() {
  for f in "$T"/log/*.log "$T"/log/*.out; do
    [ -s "$f" ] || continue
    echo "---- $f (last 15 lines)" >&2
    tail -n 15 "$f" >&2
  done
}

cleanup() {
  local rc=$? leftover=() p
  trap - EXIT INT TERM
  set +e
  if [ "$cluster_up" = 1 ]; then
    # Cancel what is still queued or running and let slurmd end its steps.
    mapfile -t ids < <(squeue -h -o %A 2>/dev/null)
    [ ${#ids[@]} -eq 0 ] || scancel "${ids[@]}" 2>/dev/null
    for _ in $(seq 1 60); do
      [ -z "$(squeue -h -o %A 2>/dev/null)" ] && break
      sleep 0.5
    done
  fi
  # Daemons, by the ids of the processes started here, newest first.
  for ((k = ${#pids[@]} - 1; k >= 0; k--)); do
    p=${pids[k]}
    kill -TERM "$p" 2>/dev/null || continue
    for _ in $(seq 1 40); do kill -0 "$p" 2>/dev/null || break; sleep 0.25; done
    kill -KILL "$p" 2>/dev/null
    wait "$p" 2>/dev/null
  done
  # Anything else this test started (a slurmstepd, a job's process) carries
  # one of the markers in its environment: it must be gone by now.
  for e in /proc/[0-9]*/environ; do
    p=${e#/proc/}; p=${p%/environ}
    [ "$p" != $$ ] || continue
    if tr '\0' '\n' 2>/dev/null < "$e" | grep -qxF -e "$jobs_marker" -e "$daemon_marker"; then
      leftover+=("$p:$(tr '\0' ' ' < "/proc/$p/cmdline" 2>/dev/null)")
      kill -KILL "$p" 2>/dev/null
    fi
  done
  if [ ${#leftover[@]} -gt 0 ]; then
    echo "test-slurm: FAIL: processes left running (killed now): ${leftover[*]}" >&2
    rc=1
  fi
  [ "$rc" = 0 ] || dump_logs
  for t in "${timings[@]}"; do log "time $t"; done
  log "time total $(since "$t_total") s"
  if [ "${RDSR_SLURM_KEEP:-}" = 1 ] || [ "$rc" != 0 ]; then
    log "kept $T"
  else
    rm -rf "$T"
  fi
  if [ "$rc" = 0 ]; then echo "test-slurm: PASS"; else echo "test-slurm: FAIL"; fi
  exit "$rc"
}
trap cleanup EXIT
trap 'echo "test-slurm: interrupted" >&2; exit 130' INT TERM

free_port() { # a TCP port nobody listens on, from $1 up
  local p=$1
  while (exec 3<>"/dev/tcp/127.0.0.1/$p") 2>/dev/null; do p=$((p + 1)); done
  echo "$p"
}
host=$(hostname -s)
ncpu=$(nproc)
ctld_port=$(free_port 16817)
slurmd_port=$(free_port $((ctld_port + 1)))
dd if=/dev/urandom of="$T/munge/munge.key" bs=1024 count=1 status=none
chmod 600 "$T/munge/munge.key"
touch "$T/etc/plugstack.conf"
cat > "$T/etc/slurm.conf" <<EOF
# One node (this host), one partition; no cgroups, no accounting database.
ClusterName=rdsrtest
SlurmctldHost=$host(127.0.0.1)
SlurmctldPort=$ctld_port
SlurmdPort=$slurmd_port
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$T/munge/munge.socket.2
StateSaveLocation=$T/state
SlurmdSpoolDir=$T/spool
SlurmctldPidFile=$T/run/slurmctld.pid
SlurmdPidFile=$T/run/slurmd.pid
SlurmctldLogFile=$T/log/slurmctld.log
SlurmdLogFile=$T/log/slurmd.log
PlugStackConfig=$T/etc/plugstack.conf
MailProg=/bin/true
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
MpiDefault=none
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
ReturnToService=2
# Finished jobs stay visible to scontrol for an hour (there is no sacct).
MinJobAge=3600
KillWait=5
NodeName=$host NodeAddr=127.0.0.1 CPUs=$ncpu State=UNKNOWN
PartitionName=rdsr Nodes=$host Default=YES MaxTime=INFINITE State=UP
EOF
export SLURM_CONF="$T/etc/slurm.conf"

t=$(now)
env "$daemon_marker" munged -F --socket="$T/munge/munge.socket.2" --key-file="$T/munge/munge.key" \
  --pid-file="$T/run/munged.pid" --log-file="$T/log/munged.log" --seed-file="$T/run/munged.seed" \
  > "$T/log/munged.out" 2>&1 &
pids+=($!)
for _ in $(seq 1 40); do [ -S "$T/munge/munge.socket.2" ] && break; sleep 0.25; done
[ -S "$T/munge/munge.socket.2" ] || fail "munged did not start (log: $T/log/munged.out)"
env "$daemon_marker" slurmctld -D -c -f "$SLURM_CONF" > "$T/log/slurmctld.out" 2>&1 &
pids+=($!)
env "$daemon_marker" slurmd -D -f "$SLURM_CONF" > "$T/log/slurmd.out" 2>&1 &
pids+=($!)
cluster_up=1
state=
for _ in $(seq 1 120); do
  for p in "${pids[@]}"; do kill -0 "$p" 2>/dev/null || fail "a daemon exited (pid $p)"; done
  state=$(sinfo -h -N -n "$host" -o %T 2>/dev/null || true)
  [ "$state" = idle ] && break
  sleep 0.5
done
[ "$state" = idle ] || fail "node $host is '${state:-unknown}', not idle, after 60 s"
timings+=("cluster start $(since "$t") s")
log "slurm up: node $host ($ncpu CPUs) idle, controller port $ctld_port, in $T"

# --- helpers --------------------------------------------------------------------
# "<task id or -> <state> <exit code>" for each record of a job (an array: each task).
job_states() {
  scontrol -o show job "$1" | tr ' ' '\n' | awk -F= '
    $1 == "ArrayTaskId" { task = $2 }
    $1 == "JobState" { st = $2 }
    $1 == "ExitCode" { print (task == "" ? "-" : task), st, $2; task = "" }'
}
job_ended() { # every record of the job in a final state
  job_states "$1" | awk '$2 ~ /^(PENDING|RUNNING|CONFIGURING|COMPLETING|SUSPENDED|REQUEUED|RESIZING|STAGE_OUT|SIGNALING)$/ { busy = 1 } END { exit busy }'
}
wait_job() { # job, seconds
  local i
  for ((i = 0; i < $2 * 2; i++)); do
    job_ended "$1" && return 0
    sleep 0.5
  done
  job_states "$1" >&2
  fail "job $1 did not end within $2 s"
}
expect_states() { # job, expected "task state exit" lines (sorted), what
  local got
  got=$(job_states "$1" | sort -n || true)
  [ "$got" = "$2" ] || fail "$3: job $1 is
$got
expected
$2"
}
submit() { # the build script's arguments; sets array_job and summary_job
  local out
  out=$(env "$jobs_marker" "$build" "$@") || fail "build-dataset.sh $* failed"
  array_job=$(sed -n 's/^array_job=//p' <<< "$out")
  summary_job=$(sed -n 's/^summary_job=//p' <<< "$out")
  [[ $array_job =~ ^[0-9]+$ && $summary_job =~ ^[0-9]+$ ]] || fail "no job ids in the script's output: $out"
}
# sha256 of every output file but the summaries (their timings may differ by
# contract) and the Slurm bookkeeping, by path relative to the output folder.
sums() {
  (cd "$1" && find . -type f ! -path './slurm/*' ! -path './summary/*' -printf '%P\n' | LC_ALL=C sort | xargs -d '\n' sha256sum)
}
same_outputs() { # reference listing, output folder, what
  if ! diff <(echo "$1") <(sums "$2") > "$T/diff.txt"; then
    head -n 20 "$T/diff.txt" >&2
    fail "$3: outputs differ from make render's (full diff: $T/diff.txt)"
  fi
}
# Checks OUT/summary/<stage>.json: objects, done, the failed object's id (or
# none) and, in prep's summary, a piece of its error.
check_summaries() { # out, objects, done, failed object, prep's error (or "" "")
  python3 - "$@" <<'PY' || fail "summaries of $1"
import json, sys
out, objects, done, bad, err = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), sys.argv[4], sys.argv[5]
for stage in ("prep", "views", "sketches", "render"):
    s = json.load(open(f"{out}/summary/{stage}.json"))
    failed = {f["object"]: f["error"] for f in s["failed"]}
    want = {bad} if bad else set()
    ok = s["objects"] == objects and s["done"] == done and set(failed) == want
    if ok and bad and stage == "prep" and err not in failed[bad]:
        ok = False
    if not ok:
        sys.exit(f"summary/{stage}.json: objects {s['objects']}, done {s['done']}, failed {failed}; "
                 f"expected {objects}, {done}, {sorted(want)} with '{err}'")
    print(f"test-slurm:   summary/{stage}.json: {s['done']} of {s['objects']} done, failed {sorted(failed)}")
PY
}

# --- the reference: a single-process make render ---------------------------------
t=$(now)
MAKEFLAGS='' make --no-print-directory -o bins render OUT="$T/ref" > "$T/log/make-render.out" 2>&1 \
  || { tail -n 20 "$T/log/make-render.out" >&2; fail "make render failed"; }
ref=$(sums "$T/ref")
nobjects=$(python3 -c 'import json,sys; print(len(json.load(open(sys.argv[1]))["objects"]))' "$T/ref/objects.json")
[ "$(find "$T/ref/shards" -name '*.tar' | wc -l)" = "$nobjects" ] || fail "make render wrote no shard for some objects"
timings+=("reference make render $(since "$t") s")
log "reference: make render, $nobjects objects"

tasks=3
all_ok=$(for ((i = 0; i < tasks; i++)); do echo "$i COMPLETED 0:0"; done)

# --- happy: 3 tasks, byte-identical ------------------------------------------------
t=$(now)
submit --collection data/example --out "$T/happy" --tasks "$tasks"
log "happy: array job $array_job, summary job $summary_job"
wait_job "$array_job" 300
wait_job "$summary_job" 120
expect_states "$array_job" "$all_ok" "happy array"
expect_states "$summary_job" "- COMPLETED 0:0" "happy summary job"
same_outputs "$ref" "$T/happy" happy
check_summaries "$T/happy" "$nobjects" "$nobjects" "" ""
timings+=("happy (3 tasks) $(since "$t") s")
log "happy: PASS (every shard, manifest.json and every other output but the summaries byte-identical to make render's)"

# --- malformed: one truncated mesh ------------------------------------------------------
# The copy sits at data/example of another folder, submitted from there, so
# that the outputs record the same collection path as the reference.
t=$(now)
bad=star-gear bad_file=star/gear.off
mkdir -p "$T/badrepo/data"
cp -r data/example "$T/badrepo/data/example"
head -c 5000 "data/example/$bad_file" > "$T/badrepo/data/example/$bad_file"
cd "$T/badrepo"
submit --collection data/example --out "$T/malformed" --tasks "$tasks"
cd "$repo"
log "malformed: array job $array_job, summary job $summary_job ($bad_file truncated)"
wait_job "$array_job" 300
wait_job "$summary_job" 120
# A malformed mesh is the data's fault, not the task's: the tasks complete
# (a rerun would fail the same way) and the summary job fails, like make.
expect_states "$array_job" "$all_ok" "malformed array"
expect_states "$summary_job" "- FAILED 1:0" "malformed summary job"
check_summaries "$T/malformed" "$nobjects" $((nobjects - 1)) "$bad" "count mismatch"
for stage in prep views sketches render; do
  [ -f "$T/malformed/failed/$stage/$bad.json" ] || fail "malformed: no failed/$stage/$bad.json"
done
slog="$T/malformed/slurm/logs/summary-$summary_job.out"
grep -q "FAILED $bad ($bad_file)" "$slog" || fail "malformed: the summary job's log ($slog) does not name $bad"
if grep -q 'did not finish' "$slog"; then fail "malformed: the summary job says a task did not finish"; fi
# The 14 others: byte-identical to the reference; the manifest lists them only.
if ! diff <(grep -v -e "$bad" -e ' shards/manifest.json$' <<< "$ref") \
  <(sums "$T/malformed" | grep -v -e "$bad" -e ' shards/manifest.json$') > "$T/diff.txt"; then
  head -n 20 "$T/diff.txt" >&2
  fail "malformed: the other objects' outputs differ from make render's"
fi
python3 - "$T/malformed/shards/manifest.json" "$bad" "$((nobjects - 1))" <<'PY' || fail "malformed: manifest"
import json, sys
m = json.load(open(sys.argv[1]))
objs = [s["object"] for s in m["shards"]]
if sys.argv[2] in objs or len(objs) != int(sys.argv[3]):
    sys.exit(f"manifest lists {len(objs)} shards: {objs}")
PY
timings+=("malformed $(since "$t") s")
log "malformed: PASS ($bad reported by every stage's summary, the summary job FAILED 1:0, the tasks COMPLETED; the other $((nobjects - 1)) objects byte-identical)"

# --- killed: scancel one task midway, resubmit it with --only --------------------------------
t=$(now)
out="$T/killed"
submit --collection data/example --out "$out" --tasks "$tasks"
log "killed: array job $array_job, summary job $summary_job"
victim=1
# Task 1's objects: every 3rd listed object from the second.
mapfile -t mine < <(python3 -c '
import json, sys
objs = [o["object"] for o in json.load(open(sys.argv[1]))["objects"]]
print("\n".join(objs[int(sys.argv[2])::int(sys.argv[3])]))' "$out/objects.json" "$victim" "$tasks")
# Midway: the task is running its last stage, render, and has written the
# shard of its first object (prep, views and sketches of all its objects
# are done, the other shards are not).
cancelled=0
for _ in $(seq 1 1200); do
  st=$(job_states "${array_job}_$victim" | awk -v v="$victim" '$1 == v { print $2 }' || true)
  if [ "$st" = RUNNING ] && compgen -G "$out/shards/*/${mine[0]}.tar" >/dev/null; then
    scancel "${array_job}_$victim"
    cancelled=1
    break
  fi
  case $st in COMPLETED|FAILED|CANCELLED|TIMEOUT) break ;; esac
  sleep 0.1
done
[ "$cancelled" = 1 ] || fail "killed: task $victim was never seen running with the shard of ${mine[0]} written (state '$st')"
wait_job "$array_job" 300
done_shards=0
for o in "${mine[@]}"; do
  compgen -G "$out/shards/*/$o.tar" >/dev/null && done_shards=$((done_shards + 1))
done
[ "$done_shards" -lt ${#mine[@]} ] || fail "killed: task $victim had written all its shards before scancel: not midway"
expect_states "$array_job" "${all_ok/$victim COMPLETED 0:0/$victim CANCELLED 0:15}" "killed array"
wait_job "$summary_job" 120
expect_states "$summary_job" "- FAILED 1:0" "killed summary job (before the resubmission)"
slog="$out/slurm/logs/summary-$summary_job.out"
grep -q "array tasks $victim of 0-$((tasks - 1)) did not finish" "$slog" \
  || fail "killed: the summary job's log ($slog) does not name task $victim as unfinished"
grep -q -- "--only $victim" "$slog" || fail "killed: the summary job's log does not say how to resubmit"
log "killed: task $victim CANCELLED with $done_shards of ${#mine[@]} shards written; summary job FAILED naming it"
first_array=$array_job
submit --out "$out" --only "$victim"
log "killed: resubmitted task $victim as array job $array_job, summary job $summary_job"
wait_job "$array_job" 300
wait_job "$summary_job" 120
expect_states "$array_job" "$victim COMPLETED 0:0" "resubmitted task"
expect_states "$summary_job" "- COMPLETED 0:0" "summary job after the resubmission"
[ "$first_array" != "$array_job" ] || fail "killed: the resubmission reused job $first_array"
same_outputs "$ref" "$out" "killed and resubmitted"
check_summaries "$out" "$nobjects" "$nobjects" "" ""
timings+=("killed + resubmitted $(since "$t") s")
log "killed: PASS (after --only $victim every output byte-identical to make render's)"
