#!/usr/bin/env bash
# Set up (if needed) and run the test suite: bash scripts/setup-and-test.sh [pytest args]
# The default suite skips tests marked slow; `-m slow` runs only those. It runs in one pytest
# worker per core (pytest-xdist; CSLAM_TEST_WORKERS=0 runs in this process), each with one
# intra-op thread (OMP_NUM_THREADS, unless set), and prints the ten slowest tests. A module
# marked xdist_group runs on one worker, so its expensive module fixture is built once.
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/setup.sh"
cd "$CSLAM_ROOT"

scratch=$(mktemp -d -t cslam-test-XXXXXX)
trap 'rm -rf "$scratch"' EXIT
export WANDB_MODE=offline WANDB_DIR="$scratch/wandb" WANDB_CONFIG_DIR="$scratch/wandb-config"
export WANDB_CACHE_DIR="$scratch/wandb-cache" MPLCONFIGDIR="$scratch/matplotlib" MPLBACKEND=Agg

workers=${CSLAM_TEST_WORKERS:-auto}
if [ "$workers" != "0" ]; then
  export OMP_NUM_THREADS=${OMP_NUM_THREADS:-1}
fi
status=0
"$CSLAM_VENV/bin/python" -m pytest -p no:cacheprovider -n "$workers" --dist loadgroup \
  --durations=10 "$@" || status=$?
if [ "$status" -eq 5 ]; then
  echo "pytest collected no tests for the given selection (exit 5); nothing failed"
  status=0
fi
exit "$status"
