#!/usr/bin/env bash
# Create the virtual environment if missing and install the project into it (idempotent).
# Sourced by setup-and-run.sh and setup-and-test.sh. The environment lives outside the clone
# (CSLAM_VENV, default ~/.venvs/continual_slam) so later runs reuse it; a stamp of pyproject.toml
# and the clone's path decides whether to reinstall.
set -euo pipefail

CSLAM_ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
CSLAM_VENV=${CSLAM_VENV:-$HOME/.venvs/continual_slam}
CSLAM_PYTHON=${CSLAM_PYTHON:-python3}
# torch and torchvision first, pinned to the builds this machine serves (override for others).
CSLAM_TORCH_SPEC=${CSLAM_TORCH_SPEC:-torch==2.14.1 torchvision==0.29.1}

if [ ! -x "$CSLAM_VENV/bin/python" ]; then
  echo "[setup] creating virtual environment $CSLAM_VENV"
  "$CSLAM_PYTHON" -m venv "$CSLAM_VENV"
fi

stamp_file="$CSLAM_VENV/.continual_slam-install"
shopt -s nullglob
CSLAM_PLUGINS=("$CSLAM_ROOT"/plugins/*/)
shopt -u nullglob
project_files=("$CSLAM_ROOT/pyproject.toml" "${CSLAM_PLUGINS[@]/%/pyproject.toml}")
wanted_stamp="$(cat "${project_files[@]}" | sha256sum | cut -d' ' -f1) $CSLAM_ROOT $CSLAM_TORCH_SPEC"
if [ "$(cat "$stamp_file" 2>/dev/null)" != "$wanted_stamp" ]; then
  echo "[setup] installing continual_slam into $CSLAM_VENV (first run takes a few minutes)"
  "$CSLAM_VENV/bin/python" -m pip install --quiet --upgrade pip
  # --no-compile: Python compiles the modules a run imports when it first imports them, instead
  # of pip byte-compiling every file of torch and its dependencies up front.
  # shellcheck disable=SC2086
  "$CSLAM_VENV/bin/python" -m pip install --quiet --no-compile $CSLAM_TORCH_SPEC
  "$CSLAM_VENV/bin/python" -m pip install --quiet --no-compile -e "$CSLAM_ROOT[dev]"
  # The example plugins are installed too, so their tests run with the suite.
  for plugin in "${CSLAM_PLUGINS[@]}"; do
    "$CSLAM_VENV/bin/python" -m pip install --quiet --no-compile -e "$plugin"
  done
  echo "$wanted_stamp" > "$stamp_file"
fi

# Experiment logging stays on this machine unless the user opts in (WANDB_MODE=online).
export WANDB_MODE=${WANDB_MODE:-offline}
export PATH="$CSLAM_VENV/bin:$PATH"
