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
  # Worlds whose frames a frozen representation embeds at once when acting (embedding inputs and
  # generated tasks); more run as a scan of such batches. Bounds the encoder's memory: MONet
  # inputs at 1,024 envs peaked at 12.0 GiB against 3.4 GiB at 256 (H100, session 47). 0: all.
  encode_batch_size: int = 256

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

  def validate(self) -> "Config":
    """This config, or ValueError naming each field whose value no run can use."""
    bad = []
    for name in _AT_LEAST_ONE:
      if getattr(self, name) < 1:
        bad.append("%s=%r must be >= 1" % (name, getattr(self, name)))
    for name in ("min_replay_steps", "updates_per_iteration", "encode_batch_size"):
      if getattr(self, name) < 0:
        bad.append("%s=%r must be >= 0" % (name, getattr(self, name)))
    for name in _POSITIVE:
      if not getattr(self, name) > 0:
        bad.append("%s=%r must be > 0" % (name, getattr(self, name)))
    for name in _UNIT_OPEN + _UNIT_CLOSED:
      value, closed = getattr(self, name), name in _UNIT_CLOSED
      if not ((value >= 0 if closed else value > 0) and value <= 1):
        bad.append("%s=%r must lie in %s0, 1]" % (name, value, "[" if closed else "("))
    for name, choices in _CHOICES.items():
      if getattr(self, name) not in choices:
        bad.append("%s=%r must be one of %s" % (name, getattr(self, name), ", ".join(choices)))
    if len(self.conv_channels) != len(self.conv_kernels) or not self.conv_channels or min(
        self.conv_channels + self.conv_kernels) < 1:
      bad.append("conv_channels=%s and conv_kernels=%s must be positive and of one length"
                 % (self.conv_channels, self.conv_kernels))
    if self.scheduler_prefix_length < -1:
      bad.append("scheduler_prefix_length=%d must be >= -1 (-1: all previous intentions)"
                 % self.scheduler_prefix_length)
    if self.min_replay_steps > self.replay_capacity:
      bad.append("min_replay_steps=%d exceeds replay_capacity=%d: the learner would never "
                 "start" % (self.min_replay_steps, self.replay_capacity))
    if bad:
      raise ValueError("bad agent config: " + "; ".join(bad))
    return self

  def to_dict(self) -> Dict[str, Any]:
    return dataclasses.asdict(self)


_AT_LEAST_ONE = ("policy_torso_size", "policy_head_size", "critic_torso_size", "critic_head_size",
                 "conv_stride", "num_samples", "sequence_length", "target_update_period",
                 "batch_size", "replay_capacity", "num_envs", "unroll_length",
                 "iterations_per_chunk", "episode_length", "switch_every",
                 "scheduler_max_table_entries", "eval_envs")
_POSITIVE = ("init_std", "min_std", "epsilon", "epsilon_mean", "epsilon_stddev", "learning_rate",
             "dual_learning_rate", "max_grad_norm", "scheduler_temperature")
# Rates and a discount in (0, 1]; a trace coefficient and a fraction in [0, 1].
_UNIT_OPEN = ("discount", "scheduler_table_lr", "gain_fast_rate", "gain_slow_rate",
              "executed_rate")
_UNIT_CLOSED = ("retrace_lambda", "main_task_fraction")
_CHOICES = {"inputs": ("state", "pixels", "embedding"),
            "scheduler": ("uniform", "sacq", "sacq_improved"),
            "sampled_q_dtype": ("float32", "bfloat16")}


def parse_override(config: Config, assignment: str) -> Config:
  """Applies one 'name=value' string, converting the value to the field's type."""
  name, text = overrides.split_assignment(assignment)
  if not hasattr(config, name):
    raise ValueError("unknown config field %r" % name)
  return config.replace(**{name: overrides.typed_like(getattr(config, name), text, name)})
