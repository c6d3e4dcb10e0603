#!/usr/bin/env bash
# Set up (if needed) and run the test suite: bash scripts/setup-and-test.sh [pytest args]
# The default suite skips tests marked slow; `-m slow` runs only those. It runs in one pytest
# worker per core (pytest-xdist; CSLAM_TEST_WORKERS=0 runs in this process), each with one
# intra-op thread (OMP_NUM_THREADS, unless set), and prints the ten slowest tests. A module
# marked xdist_group runs on one worker, so its expensive module fixture is built once.
# The tests' folders live in memory (/dev/shm) when it has 8 GiB free, unless
# CSLAM_TEST_IN_MEMORY=0: their run folders hold network states that every save flushes to
# disk, I/O wait the tests do not measure. Failed tests' folders are moved to disk at the end.
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/setup.sh"
cd "$CSLAM_ROOT"

scratch=$(mktemp -d -t cslam-test-XXXXXX)
memory=""
trap 'rm -rf "$scratch" ${memory:+"$memory"}' EXIT
basetemp=()
if [ "${CSLAM_TEST_IN_MEMORY:-1}" != "0" ] && [ -d /dev/shm ] && [ -w /dev/shm ] \
  && [ "$(df -Pk /dev/shm | awk 'NR == 2 {print $4}')" -ge $((8 * 1024 * 1024)) ]; then
  memory=$(mktemp -d -p /dev/shm cslam-test-XXXXXX)
  basetemp=(--basetemp "$memory/pytest")
fi
export WANDB_MODE=offline WANDB_DIR="$scratch/wandb" WANDB_CONFIG_DIR="$scratch/wandb-config"
export WANDB_CACHE_DIR="$scratch/wandb-cache" MPLCONFIGDIR="$scratch/matplotlib" MPLBACKEND=Agg

workers=${CSLAM_TEST_WORKERS:-auto}
if [ "$workers" != "0" ]; then
  export OMP_NUM_THREADS=${OMP_NUM_THREADS:-1}
fi
status=0
"$CSLAM_VENV/bin/python" -m pytest -p no:cacheprovider -n "$workers" --dist loadgroup \
  --durations=10 "${basetemp[@]}" "$@" || status=$?
if [ -n "$memory" ] && [ "$status" -ne 0 ] && [ "$status" -ne 5 ] && [ -d "$memory/pytest" ]; then
  kept=$(mktemp -d -t cslam-test-failed-XXXXXX)
  mv "$memory/pytest" "$kept/"
  echo "the failed tests' folders: $kept/pytest"
fi
if [ "$status" -eq 5 ]; then
  echo "pytest collected no tests for the given selection (exit 5); nothing failed"
  status=0
fi
exit "$status"
