# What tests/bench/fourleg.sh and tests/bench/sd_ablation.sh share (sourced;
# they set BIN, WORK and SHARDS).

# trained <run> <steps>: whether the run finished exactly these steps (then it is not opened again).
trained() {
  python3 -c 'import json, sys; d = json.load(open(sys.argv[1])); sys.exit(0 if d.get("finished") and d.get("steps") == int(sys.argv[2]) else 1)' \
    "$1/summary.json" "$2" 2> /dev/null
}

# ev <folder> <args...>: one rdsr-eval of the test split into $WORK/eval/<folder>, skipped when its samples.csv is there.
ev() {
  local out="$WORK/eval/$1"; shift
  [ -s "$out/samples.csv" ] || $BIN/rdsr-eval --shards "$SHARDS" --split test --points 2000 --quiet --out "$out" "$@"
}
