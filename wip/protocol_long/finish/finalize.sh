#!/usr/bin/env bash
# Run from the repository root with the venv active: copy protocol_long in, then the claims table.
set -euo pipefail
cslam results add ${SWEEP_PARENT:-/work/runs/wt_long3}/outputs/protocol_long protocol_long
python scripts/protocol_claims.py \
  --result "100 frames (32x96)" docs/results/protocol_32x96/protocol.json \
  --result "500 frames (protocol_long)" docs/results/protocol_long/protocol.json \
  --out docs/results/protocol_claims
