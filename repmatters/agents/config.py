"""Hyper-parameters of the multi-task MPO agent (paper appendix "Agent Details").

One frozen dataclass so a config is hashable (a static argument of jitted functions) and
round-trips through JSON for checkpoints and the evaluation binary.
"""

import dataclasses
from typing import Any, Dict, Tuple

from repmatters import overrides


@dataclasses.dataclass(frozen=True)
class Config:
  """Everything `make_train` needs besides the env."""

  # Inputs: 'state' (obs['features']), 'pixels' (obs['images'] + obs['proprio']) or
  # 'embedding' (a frozen representation's z + obs['proprio'], see inputs.py).
  inputs: str = "state"
  normalize_observations: bool = True  # running mean / std of vector inputs, clipped to +-5.

  # Networks (paper table): shared torsos, per-task heads, elu, layer norm + tanh on layer one.
  policy_torso_size: int = 512
  policy_head_size: int = 200
  critic_torso_size: int = 400
  critic_head_size: int = 300
  conv_channels: Tuple[int, ...] = (64, 64, 64)
  conv_kernels: Tuple[int, ...] = (4, 3, 3)
  conv_stride: int = 2
  init_std: float = 0.5  # policy std at initialisation.
  min_std: float = 1e-3

  # MPO.
  num_samples: int = 20
  # dtype of the target critic on the E-step's sampled actions ("float32" | "bfloat16"); the
  # critic's own loss stays float32.
  sampled_q_dtype: str = "float32"
  epsilon: float = 0.1  # E-step KL bound (temperature dual).
  epsilon_mean: float = 1e-3  # per action dimension.
  epsilon_stddev: float = 1e-5  # per action dimension.
  init_log_temperature: float = 1.0  # duals are softplus(x) + 1e-8 of these.
  init_log_alpha_mean: float = 1.0
  init_log_alpha_stddev: float = 10.0
  learning_rate: float = 3e-4
  dual_learning_rate: float = 1e-2
  max_grad_norm: float = 40.0

  # Critic / Retrace.
  discount: float = 0.99
  retrace_lambda: float = 1.0
  sequence_length: int = 8  # learned transitions per sampled sequence (L + 1 observations).
  target_update_period: int = 500
  batch_size: int = 512  # sequences per update (paper: 512 features, 64 pixels).

  # Replay.
  replay_capacity: int = 3_000_000  # env steps over all envs (paper: 3e6 features, 1e6 pixels).
  min_replay_steps: int = 20_000  # env steps in replay before the learner starts.

  # Acting / training loop.
  num_envs: int = 256
  unroll_length: int = 16  # env steps per env per iteration.
  # Learner updates per iteration (num_envs x unroll_length env steps): 32 is what every lift run
  # that learned used (H100 / H200, sessions 2-11, BUILD_NOTES.md): 32 x 512 sequences x 8 steps
  # = 32 sampled transitions per env step at 256 envs. Nothing has been measured to learn at 8.
  updates_per_iteration: int = 32
  iterations_per_chunk: int = 20  # iterations per jitted call (the host checkpoints in between).

  # Scheduler: 'uniform' (SAC-U), 'sacq' or 'sacq_improved'.
  scheduler: str = "sacq_improved"
  episode_length: int = 600  # overridden by env.episode_length when the env has one.
  switch_every: int = 150  # steps per intention segment.
  scheduler_temperature: float = 0.1  # eta, on mean-reward-per-step Q values.
  scheduler_table_lr: float = 0.1  # running-average rate of the Monte-Carlo Q table per sample.
  scheduler_prefix_length: int = -1  # intentions of history in a table key; -1: all previous.
  scheduler_max_table_entries: int = 1 << 22
  reward_seen_threshold: float = 0.01  # a reward above this counts as "seen".
  gain_fast_rate: float = 0.2  # per-episode EMA rates of each task's mean reward.
  gain_slow_rate: float = 0.02
  executed_rate: float = 1e-3  # per-step EMA of a task's reward while it is executed.
  # Not in the paper: this leading fraction of the envs executes the main task for whole
  # episodes (on-policy main-task data from initial states, for greedy main-task evaluation).
  main_task_fraction: float = 0.0

  # Evaluation.
  eval_envs: int = 64

  def replace(self, **changes) -> "Config":
    return dataclasses.replace(self, **changes)

  def to_dict(self) -> Dict[str, Any]:
    return dataclasses.asdict(self)


def parse_override(config: Config, assignment: str) -> Config:
  """Applies one 'name=value' string, converting the value to the field's type."""
  name, text = overrides.split_assignment(assignment)
  if not hasattr(config, name):
    raise ValueError("unknown config field %r" % name)
  return config.replace(**{name: overrides.typed_like(getattr(config, name), text, name)})
