#!/bin/bash
# Session 49 (2026-12-24, 2-core CPU, jax 0.10.2): a population of two seeds with colour
# segmentation as inputs, then a second population started from the first's two warm starts
# (train_agent --warm_start=<seed 0's>,<seed 1's>). Tiny networks; a check that it runs, not a
# measurement of learning. Run from the repository root.
set -euo pipefail
export XLA_FLAGS=--xla_cpu_use_fusion_emitters=false
tiny="--override=policy_torso_size=16 --override=policy_head_size=16 --override=critic_torso_size=16
  --override=critic_head_size=16 --override=batch_size=4 --override=min_replay_steps=16
  --override=unroll_length=4"
common="--task=lift --inputs=colour_segmentation --representation_size=2
  --representation_dir=docs/representations/colour_segmentation --num_envs=2 --num_seeds=2
  --progress=false $tiny"
rm -rf /tmp/popcheck /tmp/popcheck2
python3 experiments/train_agent.py $common --total_env_steps=64 --workdir=/tmp/popcheck/seed_{seed}
for s in 0 1; do
  JAX_PLATFORMS=cpu python3 experiments/export_warm_start.py --workdir=/tmp/popcheck/seed_$s
done
python3 experiments/train_agent.py $common --total_env_steps=320 --workdir=/tmp/popcheck2/seed_{seed} \
  --warm_start=/tmp/popcheck/seed_0/warm_start.npz,/tmp/popcheck/seed_1/warm_start.npz
