#!/bin/bash
# A push warm start ($WARM_START, default docs/warm_starts/agent_push.npz) under its own SAC-Q
# schedule, 32 evaluation episodes per layout (default: the "unsolved" layout and "balanced"),
# then each cube's distance to its target per episode (docs/measurements/cpu_s26/push_cube_distances.py),
# written to $HERE (default docs/measurements/cpu_s42).
# Session 42 (CPU, jax 0.10.2, JAX physics): the 19.01M warm start, which docs/warm_starts held
# until session 45 (`git show e42e7c4:docs/warm_starts/agent_push.npz > /tmp/push_19.01M.npz`,
# then WARM_START=/tmp/push_19.01M.npz).
# Session 45: the 27.12M warm start, `HERE=docs/measurements/cpu_s45 LAYOUTS=unsolved bash <this>`.
# FIGURE_TAG=T also draws each layout's distances per step, to
# docs/figures/push_cube_distances_T_cpu.png (the unsolved layout) or ..._T_<layout>_cpu.png.
# The traces (1.4 MB gzipped) are left out of the repo: this script makes them again.
set -euo pipefail
cd "$(git rev-parse --show-toplevel)"
export XLA_FLAGS=--xla_cpu_use_fusion_emitters=false
here=${HERE:-docs/measurements/cpu_s42}
w=${TMPDIR:-/tmp}/$(basename "$here")/pushw
[ -d "$w/checkpoints" ] || python3 experiments/train_agent.py --task=push \
  --warm_start="${WARM_START:-docs/warm_starts/agent_push.npz}" --total_env_steps=0 --workdir="$w" --progress=false
mkdir -p "$here"
for layout in ${LAYOUTS:-unsolved balanced}; do
  python3 experiments/evaluate.py --workdir="$w" --num_envs=32 --all_tasks=false --scheduled \
    --trace_envs=32 --env_override=push_layout=$layout --output=$here/eval_push_scheduled_$layout.json
  figure=()
  if [ -n "${FIGURE_TAG:-}" ]; then
    suffix=$([ "$layout" = unsolved ] && echo "" || echo "_$layout")
    figure=(docs/figures/push_cube_distances_${FIGURE_TAG}${suffix}_cpu.png)
  fi
  python3 docs/measurements/cpu_s26/push_cube_distances.py \
    $here/eval_push_scheduled_${layout}_trace.csv $here/push_cube_distances_$layout.json "${figure[@]}"
  rm $here/eval_push_scheduled_${layout}_trace.csv
done
