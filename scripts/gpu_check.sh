#!/usr/bin/env bash
# GPU check of the mujoco_warp backend, run on a machine with an NVIDIA GPU from the repository root:
#   1. installs the gpu extra (scripts/gpu_env.sh: the carried wheel kit of scripts/gpu_wheels.sh, else pip);
#   2. runs tests/sim/test_warp_backend.py on cuda:0 (parity with native mujoco, subset resets,
#      randomisation hooks, CUDA-graph replay == eager stepping);
#   3. measures throughput at 1024, 4096 and 8192 worlds (4 physics steps per control step).
# Results go to $OUT (default /tmp/anybody_gpu_check): gpu_tests.log, gpu_bench.json, gpu_bench.log.
#
#   bash scripts/gpu_check.sh            # the check
#   bash scripts/gpu_check.sh --stash    # only keep the carried kit part(s) in /tmp/anybody_whl (see gpu_wheels.sh)
set -uo pipefail
cd "$(dirname "$0")/.."
OUT="${OUT:-/tmp/anybody_gpu_check}"
source scripts/gpu_env.sh
python3 -c "import mujoco_warp, warp; print('mujoco_warp', mujoco_warp.__version__, 'warp', warp.__version__)" \
  | tee -a "$OUT/gpu_device.txt"

status=0
ANYBODY_WARP_DEVICE=cuda:0 timeout 300 python3 -m pytest tests/sim/test_warp_backend.py -q -p no:cacheprovider \
  --durations=10 2>&1 | tee "$OUT/gpu_tests.log" || status=1
timeout 240 python3 benchmarks/bench_gpu.py --envs 1024 4096 8192 --seconds 3 --json "$OUT/gpu_bench.json" 2>&1 \
  | tee "$OUT/gpu_bench.log" || status=1
exit $status
