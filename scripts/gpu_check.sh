#!/usr/bin/env bash
# GPU readiness, for a session lent a GPU (the device tool), in under 10 minutes:
#   bash scripts/gpu_check.sh [OUTPUT_JSON]     (default: gpu_check.json, or $OUT/gpu_check.json)
# 1. tests/gpu: the hand-written autograd Functions (gradcheck), the loss and its gradients
#    against the CPU, the fast path against the naive step, all on CUDA, and every add-on's run
#    resumed on CUDA from a state loaded on the CPU;
# 2. the benchmark at 192x640, dual, c = 5, one replay environment: the exact step (and the
#    naive one beside it), adaptation=fast, the exact step under bfloat16 autocast, and the
#    asynchronous mode's pose latency at the toy camera's 10 Hz;
# and writes every figure to one JSON for the docs (docs/performance.md, "GPU").
# Without a CUDA device it says so, runs the same steps on the CPU at 32x96 with one timed
# frame (a dry run of the script itself, "dry_run": true in the JSON) and exits 0.
set -uo pipefail
cd "$(dirname "$0")/.."
python=${PYTHON:-python}
output=${1:-${OUT:+$OUT/}gpu_check.json}
scratch=$(mktemp -d -t cslam-gpu-check-XXXXXX)
trap 'rm -rf "$scratch"' EXIT
export WANDB_MODE=offline MPLBACKEND=Agg

if "$python" -c "import sys, torch; sys.exit(0 if torch.cuda.is_available() else 1)"; then
    device=cuda size=(--height 192 --width 640) frames=(--frames 20 --warmup 3) dry_run=false
    "$python" -c "import torch; print('GPU:', torch.cuda.get_device_name(0))"
else
    echo "gpu_check: no CUDA device; a dry run on the CPU at 32x96 (the GPU figures need a GPU)"
    device=cpu size=(--height 32 --width 96) frames=(--frames 1 --warmup 1) dry_run=true
fi

status=0
step() {  # step NAME TIMEOUT_S COMMAND...: run it, keep its output, note a failure
    local name=$1 limit=$2
    shift 2
    echo "gpu_check: $name"
    if ! timeout "$limit" "$@" >"$scratch/$name.out" 2>"$scratch/$name.err"; then
        echo "gpu_check: $name failed; the end of its output:" >&2
        tail -n 20 "$scratch/$name.err" >&2
        status=1
    fi
}

step tests 300 env CSLAM_PARITY_DEVICE="$device" "$python" -m pytest -p no:cacheprovider -q tests/gpu
bench=("$python" scripts/benchmark.py --device "$device" --strategy dual --cycles 5 --replay 1
    "${size[@]}" "${frames[@]}" --json)
step exact 150 "${bench[@]}" --compare-naive
step fast 90 "${bench[@]}" adaptation=fast
step bf16 90 "${bench[@]}" adaptation.autocast=bfloat16
step asynchronous 90 "${bench[@]}" --asynchronous --max-lag-frames 10

"$python" - "$scratch" "$output" "$dry_run" <<'PY'
import json
import subprocess
import sys
from pathlib import Path

scratch, output, dry_run = Path(sys.argv[1]), Path(sys.argv[2]), sys.argv[3] == "true"
result = {
    "dry_run": dry_run,
    "git": subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True).stdout.strip(),
    "tests": (scratch / "tests.out").read_text().strip().splitlines()[-1:],
}
for name in ("exact", "fast", "bf16", "asynchronous"):
    text = (scratch / f"{name}.out").read_text().strip() if (scratch / f"{name}.out").exists() else ""
    result[name] = json.loads(text.splitlines()[-1]) if text else None
exact = result["exact"] or {}
if exact.get("seconds_per_frame"):
    result["frames_per_second"] = {
        name: 1.0 / result[name]["seconds_per_frame"]
        for name in ("exact", "fast", "bf16")
        if result[name]
    }
output.parent.mkdir(parents=True, exist_ok=True)
output.write_text(json.dumps(result, indent=2) + "\n")
print(f"gpu_check: wrote {output}")
PY
exit "$status"
