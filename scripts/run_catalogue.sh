#!/usr/bin/env bash
# The catalogue table's protocol (conf/experiment/catalogue.yaml), as it was run for the docs:
#   bash scripts/run_catalogue.sh OUTPUT_DIR
# 1. the pre-training and `fixed` (two threads), 2. the strategies in two halves side by side
# (one thread each: on two cores this finishes sooner than one two-thread run after the other),
# 3. experiment=catalogue over the whole list, which finds every scene finished and writes
# OUTPUT_DIR/protocol.json and its tables (the command protocol.json records).
# A stopped run resumes when started again with the same OUTPUT_DIR: finished scenes are kept.
# Logs: OUTPUT_DIR.{fixed,first,second,merge}.log. PYTHON names the interpreter (default python).
set -euo pipefail
out=${1:?usage: bash scripts/run_catalogue.sh OUTPUT_DIR}
python=${PYTHON:-python}
cd "$(dirname "$0")/.."

run() {
    local log=$1 threads=$2
    shift 2
    OMP_NUM_THREADS=$threads "$python" train.py experiment=catalogue logger=none \
        "hydra.run.dir=$out" "$@" >"$out.$log.log" 2>&1
}

run fixed 2 'protocol.strategies=[fixed]'
# two halves of about equal cost (per replicate: dual, dual_ewc cost about twice general)
run first 1 'protocol.strategies=[dual,dual_ewc,expert_distill,general_der]' &
first=$!
run second 1 'protocol.strategies=[general,general_si,general_mas,general_agem,general_agem_unprojected]' &
second=$!
status=0
wait "$first" || status=$?
wait "$second" || status=$?
if [ "$status" -ne 0 ]; then
    echo "a half failed (exit $status): see $out.first.log and $out.second.log" >&2
    exit "$status"
fi
run merge 1
tail -n 40 "$out.merge.log"
