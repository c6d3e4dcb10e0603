#!/usr/bin/env bash
# The catalogue table's protocol (conf/experiment/catalogue.yaml), as it was run for the docs:
#   bash scripts/run_catalogue.sh OUTPUT_DIR
# 1. the pre-training and `fixed` (two threads) in OUTPUT_DIR, 2. the strategies in two halves
# side by side (one thread each: on two cores this finishes sooner than one two-thread run after
# the other), each half in a run folder of its own (OUTPUT_DIR.first, OUTPUT_DIR.second: one
# process per run folder, continual_slam.run_lock) that finds the cached pre-training, 3. the
# halves' finished runs moved into OUTPUT_DIR and experiment=catalogue over the whole list there,
# which finds every scene finished and writes OUTPUT_DIR/protocol.json and its tables (the
# command protocol.json records).
# A stopped run resumes when started again with the same OUTPUT_DIR: finished scenes are kept.
# Logs: OUTPUT_DIR.{fixed,first,second,merge}.log. PYTHON names the interpreter (default python).
set -euo pipefail
out=${1:?usage: bash scripts/run_catalogue.sh OUTPUT_DIR}
python=${PYTHON:-python}
cd "$(dirname "$0")/.."

run() {
    local log=$1 dir=$2 threads=$3
    shift 3
    OMP_NUM_THREADS=$threads "$python" train.py experiment=catalogue logger=none \
        "hydra.run.dir=$dir" "$@" >"$out.$log.log" 2>&1
}

# move a half's runs into OUTPUT_DIR (a run already there is kept and the half's copy left)
gather() {
    local half=$1 runs run
    for runs in "$half"/replicate_*/runs; do
        [ -d "$runs" ] || continue
        mkdir -p "$out/${runs#"$half"/}"
        for run in "$runs"/*; do
            [ -e "$out/${run#"$half"/}" ] || mv "$run" "$out/${run#"$half"/}"
        done
    done
}

run fixed "$out" 2 'protocol.strategies=[fixed]'
# two halves of about equal cost (per replicate: dual, dual_ewc cost about twice general)
run first "$out.first" 1 'protocol.strategies=[dual,dual_ewc,expert_distill,general_der]' &
first=$!
run second "$out.second" 1 \
    'protocol.strategies=[general,general_si,general_mas,general_agem,general_agem_unprojected]' &
second=$!
status=0
wait "$first" || status=$?
wait "$second" || status=$?
if [ "$status" -ne 0 ]; then
    echo "a half failed (exit $status): see $out.first.log and $out.second.log" >&2
    exit "$status"
fi
gather "$out.first"
gather "$out.second"
run merge "$out" 1
tail -n 40 "$out.merge.log"
