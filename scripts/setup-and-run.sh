#!/usr/bin/env bash
# Set up (if needed) and run the main job on the embedded default: bash scripts/setup-and-run.sh [overrides]
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/setup.sh"
cd "$CSLAM_ROOT"
exec "$CSLAM_VENV/bin/python" train.py "$@"
