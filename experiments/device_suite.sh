#!/usr/bin/env bash
# One device visit: versions, env benchmarks (jax + warp), expert success rates, render benchmarks.
# Run on the GPU machine after `source .device/prelude.sh` (see BUILD_NOTES.md). Writes $OUT/*.
set -uo pipefail
OUT=${OUT:-/tmp/out}
mkdir -p "$OUT"
export PYTHONUNBUFFERED=1
{ date -u; nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader;
  python3 -m pip list 2>/dev/null | grep -i -E "^(jax|jaxlib|jax-cuda|mujoco|warp|flax|optax|orbax|numpy) "; } > "$OUT/versions.txt"
cat "$OUT/versions.txt"
STAGES=${STAGES:-"env experts render"}
for stage in $STAGES; do
  case $stage in
    env)
      for impl in ${IMPLS:-warp jax}; do for n in 4096 8192; do
        timeout 300 python3 experiments/benchmark_env.py --impl=$impl --num_envs=$n --steps=${STEPS:-40} \
          --json_out="$OUT/bench_env.jsonl" 2>&1 | grep -v -E "^Module|took .* ms" | tail -3
      done; done ;;
    experts)
      timeout 400 python3 experiments/rollout.py --num_envs=64 --impl=${EXPERT_IMPL:-warp} --gif='' \
        --json_out="$OUT/experts.json" 2>&1 | grep -v -E "^Module|took .* ms|rollout:" | tail -5 ;;
    render)
      if [ -f experiments/benchmark_render.py ]; then
        for backend in ${RENDER_BACKENDS:-jax warp}; do for cams in front_left front_left,front_right,back_left; do
          for n in 4096 8192; do
            timeout 240 python3 experiments/benchmark_render.py --backend=$backend --num_envs=$n \
              --image_size=64 --cameras=$cams 2>&1 | grep -v -E "^Module|took .* ms" \
              | tee -a "$OUT/bench_render.log" | tail -4
          done; done; done
      fi ;;
  esac
done
