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
# "bytecode": installs made before the compile step below get it on their next run
wanted_stamp="$(cat "${project_files[@]}" | sha256sum | cut -d' ' -f1) $CSLAM_ROOT $CSLAM_TORCH_SPEC bytecode"
if [ "$(cat "$stamp_file" 2>/dev/null)" != "$wanted_stamp" ]; then
  echo "[setup] installing continual_slam into $CSLAM_VENV (first run takes a few minutes)"
  "$CSLAM_VENV/bin/python" -m pip install --quiet --upgrade pip
  # shellcheck disable=SC2086
  "$CSLAM_VENV/bin/python" -m pip install --quiet --no-compile $CSLAM_TORCH_SPEC
  "$CSLAM_VENV/bin/python" -m pip install --quiet --no-compile -e "$CSLAM_ROOT[dev]"
  # The example plugins are installed too, so their tests run with the suite.
  for plugin in "${CSLAM_PLUGINS[@]}"; do
    "$CSLAM_VENV/bin/python" -m pip install --quiet --no-compile -e "$plugin"
  done
  # Byte-compile the installed packages once, on every core (pip's own compile is serial).
  # Where PYTHONDONTWRITEBYTECODE is set (as on the project's machines) Python never writes a
  # .pyc, so without this every process compiles lightning, torchmetrics, torchvision, scipy
  # and matplotlib from source again: `import lightning` took 13.1 s instead of 6.6 s, and the
  # suite starts dozens of train.py processes. -qq: a few packages ship files of Python 2
  # syntax (test data) that cannot compile, which is expected.
  site_packages=$("$CSLAM_VENV/bin/python" -c "import sysconfig; print(sysconfig.get_paths()['purelib'])")
  "$CSLAM_VENV/bin/python" -m compileall -qq -j 0 "$site_packages" || true
  echo "$wanted_stamp" > "$stamp_file"
fi

# Experiment logging stays on this machine unless the user opts in (WANDB_MODE=online).
export WANDB_MODE=${WANDB_MODE:-offline}
export PATH="$CSLAM_VENV/bin:$PATH"
