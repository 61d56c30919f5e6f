#!/bin/bash
# Session 50: does a warm-started run compile its training program more than once? (CPU, tiny)
set -euo pipefail
cd "$(dirname "$0")/../../.."  # the repository root
export XLA_FLAGS=--xla_cpu_use_fusion_emitters=false JAX_PLATFORMS=cpu
tiny="--override=policy_torso_size=16 --override=policy_head_size=16 --override=critic_torso_size=16
  --override=critic_head_size=16 --override=batch_size=4 --override=min_replay_steps=16
  --override=unroll_length=4"
common="--task=lift --inputs=state --num_envs=2 --progress=false --physics=jax $tiny"
rm -rf /tmp/wscheck/a /tmp/wscheck/b
JAX_LOG_COMPILES=1 python3 experiments/train_agent.py $common --total_env_steps=64 --workdir=/tmp/wscheck/a > /tmp/wscheck/a.log 2>&1
python3 experiments/export_warm_start.py --workdir=/tmp/wscheck/a > /tmp/wscheck/export.log 2>&1
JAX_LOG_COMPILES=1 python3 experiments/train_agent.py $common --total_env_steps=480 --workdir=/tmp/wscheck/b --warm_start=/tmp/wscheck/a/warm_start.npz > /tmp/wscheck/b.log 2>&1
echo finished
