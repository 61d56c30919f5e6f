#!/bin/bash
# Session 42 (CPU): do the Warp modules that tools/device/warp_kernels.py traces here, at the
# device's versions, match those the GPU loaded in sessions 36-41 (agent logs under
# docs/measurements/)? Needs a site with mujoco 4.0.1, mujoco-mjx 3.17.0 and warp-lang 1.18.0 for
# this machine's Python as $1 (tools/device/warp_kernels.sh builds one under $TMPDIR).
# Writes gpu_modules.txt, cpu_modules.txt (name and 7-hex hash per line) and prints the diff.
set -euo pipefail
cd "$(git rev-parse --show-toplevel)"
here=docs/measurements/cpu_s42
grep -rhoE "Module \S+ [0-9a-f]{7} load on device 'cuda:0'" docs/measurements/2026-12-2* \
  | awk '{print $2, $3}' | sort -u > $here/gpu_modules.txt
PYTHONPATH="$1:$PWD" python3 tools/device/warp_kernels.py --out=/dev/null --list 2>/dev/null \
  | awk '$1 ~ /^[0-9]+$/ && $2 ~ /^wp_/ {print $2}' | sed -E 's/^wp_//; s/_([0-9a-f]{7})$/ \1/' | sort \
  > $here/cpu_modules.txt
wc -l $here/gpu_modules.txt $here/cpu_modules.txt
diff $here/gpu_modules.txt $here/cpu_modules.txt && echo "identical"
