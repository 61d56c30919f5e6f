"""Intention schedulers as explicit, jittable state machines batched over envs.

An episode of E steps is split into H = ceil(E / xi) segments of xi steps; at the start of each
segment every env picks the intention (the task whose policy acts) for that segment.

- 'uniform' (SAC-U): a uniformly random task per segment.
- 'sacq' (SAC-Q, Riedmiller et al. 2018): uniform until any main-task reward has been seen, then
  P(T_h | T_{1:h-1}) = softmax_k(Q[h, T_{1:h-1}, k] / eta), where Q is a Monte-Carlo table of the
  main-task return from segment h to the episode's end after choosing k at h given the prefix.
- 'sacq_improved' (paper appendix "Improved Q-Scheduler"): one table per task (every episode
  updates every table with that task's returns, in hindsight). Before the first main-task reward,
  each episode picks a stand-in auxiliary whose table drives its choices: never one whose reward
  was never seen (above `reward_seen_threshold`), nor one already solved at the initial state
  (its first-step reward at least the average reward it yields while being executed), sampled in
  proportion to the recent gain of its average reward per episode (fast minus slow moving average
  over all data, any intention). No candidate: uniform for that episode. After the first main
  reward, the main task's table drives every new episode, as in SAC-Q.

Table values are the mean reward per step over the remaining segments (undiscounted return
divided by its number of steps), so eta acts on a [0, 1] scale for rewards in [0, 1]. Entries are
running averages; k samples of the same entry in one step move it by 1 - (1 - lr)^k toward
their mean. The key of an entry is (segment h, the last m intentions before h, choice); m =
`prefix_length` (all previous by default, shortened when the table would be too big).

Because the stand-in must see the initial state's reward, an improved-scheduler episode before
the first main reward starts with a provisional uniform intention; after the first step the
stand-in is chosen and segment 0's intention is redrawn from its table.
"""

import dataclasses
import math
from typing import Dict, List, Tuple

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from repmatters.agents.config import Config

KINDS = ("uniform", "sacq", "sacq_improved")
UNIFORM = -1  # stand_in value: uniform choices for the episode.
# SchedulerState fields with a leading env axis [N, ...] (the running episodes); the others are
# global (the tables and statistics of what the run learned).
PER_ENV_FIELDS = ("intention", "segment", "step", "history", "segment_returns", "stand_in",
                  "pending")


@struct.dataclass
class SchedulerState:
  intention: jax.Array  # int32[N] task executed now
  segment: jax.Array  # int32[N] current segment h
  step: jax.Array  # int32[N] steps done in the current episode
  history: jax.Array  # int32[N, H] intention of each segment (-1: not reached)
  segment_returns: jax.Array  # f32[N, H, K] reward sums of every task in each segment
  stand_in: jax.Array  # int32[N] task whose table drives the episode, or UNIFORM
  pending: jax.Array  # bool[N] stand-in still to choose after the first step (improved)
  q_table: jax.Array  # f32[J, H, P, K] J tables (1 for SAC-Q, K for the improved rule)
  main_reward_seen: jax.Array  # bool[]
  reward_seen: jax.Array  # bool[K]
  executed_reward: jax.Array  # f32[K] moving average of r_k while intention k runs
  executed_known: jax.Array  # bool[K]
  reward_fast: jax.Array  # f32[K] fast moving average of per-episode mean reward
  reward_slow: jax.Array  # f32[K] slow moving average
  episodes: jax.Array  # f32[] finished episodes


@dataclasses.dataclass(frozen=True)
class Scheduler:
  """Scheduler transitions; all methods are pure and jittable (the instance is static)."""
  kind: str
  num_tasks: int
  main_task: int
  episode_length: int
  switch_every: int
  temperature: float = 0.1
  table_lr: float = 0.1
  prefix_length: int = -1
  max_table_entries: int = 1 << 22
  reward_seen_threshold: float = 0.01
  gain_fast_rate: float = 0.2
  gain_slow_rate: float = 0.02
  executed_rate: float = 1e-3
  main_task_fraction: float = 0.0  # leading fraction of envs that always run the main task

  def __post_init__(self):
    if self.kind not in KINDS:
      raise ValueError("scheduler %r is not one of %s" % (self.kind, KINDS))
    if not 0 <= self.main_task < self.num_tasks:
      raise ValueError("main_task %d out of range" % self.main_task)
    if not 0.0 <= self.main_task_fraction <= 1.0:
      raise ValueError("main_task_fraction must be in [0, 1], got %r" % self.main_task_fraction)

  # Static sizes.

  @property
  def num_segments(self) -> int:
    return max(1, math.ceil(self.episode_length / self.switch_every))

  @property
  def num_tables(self) -> int:
    return self.num_tasks if self.kind == "sacq_improved" else 1

  @property
  def history_length(self) -> int:
    """m: previous intentions in a table key."""
    if self.kind == "uniform":
      return 0
    m = self.num_segments - 1
    if self.prefix_length >= 0:
      m = min(m, self.prefix_length)
    while m > 0 and self._entries(m) > self.max_table_entries:
      m -= 1
    return m

  def _entries(self, m: int) -> int:
    return self.num_tables * self.num_segments * (self.num_tasks + 1)**m * self.num_tasks

  @property
  def num_prefixes(self) -> int:
    return (self.num_tasks + 1)**self.history_length

  # Helpers.

  def prefix_code(self, history: jax.Array, segment: jax.Array) -> jax.Array:
    """history int32[N, H], segment int32[N] -> int32[N] code of the last m intentions before h."""
    code = jnp.zeros(segment.shape, jnp.int32)
    for i in range(self.history_length):
      pos = segment - 1 - i
      value = jnp.take_along_axis(history, jnp.maximum(pos, 0)[:, None], axis=1)[:, 0] + 1
      code = code + jnp.where(pos >= 0, value, 0) * (self.num_tasks + 1)**i
    return code

  def _table_index(self, task: jax.Array) -> jax.Array:
    if self.kind == "sacq_improved":
      return jnp.maximum(task, 0)
    return jnp.zeros_like(task)

  def table_logits(self, state: SchedulerState, stand_in: jax.Array, segment: jax.Array,
                   history: jax.Array) -> jax.Array:
    """f32[N, K] choice logits (zeros, i.e. uniform, where stand_in is UNIFORM)."""
    if self.kind == "uniform":
      return jnp.zeros(stand_in.shape + (self.num_tasks,), jnp.float32)
    code = self.prefix_code(history, segment)
    q = state.q_table[self._table_index(stand_in), segment, code]  # [N, K]
    return jnp.where((stand_in >= 0)[:, None], q / self.temperature, 0.0)

  def plan_table(self, plan) -> np.ndarray:
    """f32[1, H, P, K]: a table whose greedy schedule (the evaluation's, argmax per row) runs
    `plan` (task indices, one per segment from the first; the last one holds for the segments
    after it) whatever ran before: each row of segment h is one-hot at plan[h]."""
    plan = [int(t) for t in plan]
    if not plan:
      raise ValueError("a schedule needs at least one intention")
    if len(plan) > self.num_segments:
      raise ValueError("a schedule of %d intentions is longer than the episode's %d segments "
                       "(%d steps, a switch every %d)" % (len(plan), self.num_segments,
                                                          self.episode_length, self.switch_every))
    bad = [t for t in plan if not 0 <= t < self.num_tasks]
    if bad:
      raise ValueError("schedule intentions %s out of range [0, %d)" % (bad, self.num_tasks))
    plan = plan + plan[-1:] * (self.num_segments - len(plan))
    table = np.zeros((1, self.num_segments, self.num_prefixes, self.num_tasks), np.float32)
    table[0, np.arange(self.num_segments), :, plan] = 1.0
    return table

  def pinned(self, num_envs: int) -> jax.Array:
    """bool[N]: envs that execute the main task for whole episodes (the first ones)."""
    return jnp.arange(num_envs) < int(round(self.main_task_fraction * num_envs))

  def _choose(self, key, state, stand_in, segment, history) -> jax.Array:
    choice = jax.random.categorical(key, self.table_logits(state, stand_in, segment, history))
    if self.main_task_fraction > 0.0:
      choice = jnp.where(self.pinned(choice.shape[0]), self.main_task, choice)
    return choice

  def _episode_stand_in(self, state: SchedulerState, num_envs: int):
    """(stand_in, pending) for episodes that start now."""
    shape = (num_envs,)
    main = jnp.full(shape, self.main_task, jnp.int32)
    uniform = jnp.full(shape, UNIFORM, jnp.int32)
    if self.kind == "uniform":
      return uniform, jnp.zeros(shape, bool)
    if self.kind == "sacq":
      return jnp.where(state.main_reward_seen, main, uniform), jnp.zeros(shape, bool)
    pending = jnp.broadcast_to(~state.main_reward_seen, shape)
    return jnp.where(pending, uniform, main), pending

  def _start_episodes(self, state: SchedulerState, key: jax.Array,
                      mask: jax.Array) -> SchedulerState:
    """Resets the per-episode fields where mask and picks the first intention."""
    num_envs = mask.shape[0]
    stand_in, pending = self._episode_stand_in(state, num_envs)
    history = jnp.full((num_envs, self.num_segments), -1, jnp.int32)
    segment = jnp.zeros((num_envs,), jnp.int32)
    first = self._choose(key, state, stand_in, segment, history)
    history = history.at[:, 0].set(first)
    m = mask[:, None]
    return state.replace(
        intention=jnp.where(mask, first, state.intention),
        segment=jnp.where(mask, 0, state.segment),
        step=jnp.where(mask, 0, state.step),
        history=jnp.where(m, history, state.history),
        segment_returns=jnp.where(m[..., None], 0.0, state.segment_returns),
        stand_in=jnp.where(mask, stand_in, state.stand_in),
        pending=jnp.where(mask, pending, state.pending))

  # Transitions.

  def init(self, key: jax.Array, num_envs: int) -> SchedulerState:
    k, h = self.num_tasks, self.num_segments
    state = SchedulerState(
        intention=jnp.zeros((num_envs,), jnp.int32),
        segment=jnp.zeros((num_envs,), jnp.int32),
        step=jnp.zeros((num_envs,), jnp.int32),
        history=jnp.full((num_envs, h), -1, jnp.int32),
        segment_returns=jnp.zeros((num_envs, h, k), jnp.float32),
        stand_in=jnp.full((num_envs,), UNIFORM, jnp.int32),
        pending=jnp.zeros((num_envs,), bool),
        q_table=jnp.zeros((self.num_tables, h, self.num_prefixes, k), jnp.float32),
        main_reward_seen=jnp.array(False),
        reward_seen=jnp.zeros((k,), bool),
        executed_reward=jnp.zeros((k,), jnp.float32),
        executed_known=jnp.zeros((k,), bool),
        reward_fast=jnp.zeros((k,), jnp.float32),
        reward_slow=jnp.zeros((k,), jnp.float32),
        episodes=jnp.float32(0.0))
    return self._start_episodes(state, key, jnp.ones((num_envs,), bool))

  def update(self, state: SchedulerState, key: jax.Array, rewards: jax.Array,
             done: jax.Array) -> SchedulerState:
    """Observes one env step of every env: rewards f32[N, K] of the transition, done f32[N]."""
    k_tasks, h_segments = self.num_tasks, self.num_segments
    start_key, resolve_key, stand_key, switch_key = jax.random.split(key, 4)
    rewards = jnp.nan_to_num(rewards.astype(jnp.float32))
    ends = done > 0.5
    seg_onehot = jax.nn.one_hot(state.segment, h_segments)  # [N, H]
    state = state.replace(
        segment_returns=state.segment_returns + seg_onehot[..., None] * rewards[:, None, :],
        step=state.step + 1)

    # Statistics over all envs.
    seen_now = jnp.any(rewards > self.reward_seen_threshold, axis=0)  # [K]
    exec_onehot = jax.nn.one_hot(state.intention, k_tasks)  # [N, K]
    exec_count = jnp.sum(exec_onehot, axis=0)
    exec_mean = jnp.sum(exec_onehot * rewards, axis=0) / jnp.maximum(exec_count, 1.0)
    has_exec = exec_count > 0
    moved = jnp.where(state.executed_known,
                      state.executed_reward + self.executed_rate *
                      (exec_mean - state.executed_reward), exec_mean)
    state = state.replace(
        reward_seen=state.reward_seen | seen_now,
        main_reward_seen=state.main_reward_seen | seen_now[self.main_task],
        executed_reward=jnp.where(has_exec, moved, state.executed_reward),
        executed_known=state.executed_known | has_exec)

    # Episode ends: Monte-Carlo table and gain statistics, then fresh episodes.
    state = jax.lax.cond(jnp.any(ends), lambda s: self._finish_episodes(s, ends),
                         lambda s: s, state)
    state = self._start_episodes(state, start_key, ends)

    # Improved rule: choose the stand-in after an episode's first step, redraw segment 0.
    if self.kind == "sacq_improved":
      resolve = state.pending & (state.step == 1) & ~ends
      stand_in = self.sample_stand_in(state, stand_key, rewards)
      stand_in = jnp.where(state.main_reward_seen, self.main_task, stand_in)
      stand_in = jnp.where(resolve, stand_in, state.stand_in)
      redrawn = self._choose(resolve_key, state, stand_in, state.segment, state.history)
      redraw = resolve & (stand_in >= 0)
      history = state.history.at[:, 0].set(jnp.where(redraw, redrawn, state.history[:, 0]))
      state = state.replace(
          stand_in=stand_in, pending=state.pending & ~resolve, history=history,
          intention=jnp.where(redraw, redrawn, state.intention))

    # Segment boundaries.
    boundary = (~ends & (state.step % self.switch_every == 0) &
                (state.segment < h_segments - 1))
    segment = state.segment + boundary.astype(jnp.int32)
    choice = self._choose(switch_key, state, state.stand_in, segment, state.history)
    rows = jnp.arange(segment.shape[0])
    current = state.history[rows, segment]
    history = state.history.at[rows, segment].set(jnp.where(boundary, choice, current))
    return state.replace(segment=segment, history=history,
                         intention=jnp.where(boundary, choice, state.intention))

  def stand_in_candidates(self, state: SchedulerState, first_rewards: jax.Array) -> jax.Array:
    """bool[N, K]: auxiliaries eligible as stand-in given each env's first-step rewards."""
    aux = jnp.arange(self.num_tasks) != self.main_task
    solved = state.executed_known[None] & (first_rewards >= state.executed_reward[None])
    return aux[None] & state.reward_seen[None] & ~solved

  def stand_in_weights(self, state: SchedulerState, first_rewards: jax.Array) -> jax.Array:
    """f32[N, K] unnormalised probabilities: recent reward gain (tiny floor) on candidates."""
    gain = jnp.maximum(state.reward_fast - state.reward_slow, 0.0) + 1e-6  # [K]
    return jnp.where(self.stand_in_candidates(state, first_rewards), gain[None], 0.0)

  def sample_stand_in(self, state: SchedulerState, key: jax.Array,
                      first_rewards: jax.Array) -> jax.Array:
    weights = self.stand_in_weights(state, first_rewards)
    choice = jax.random.categorical(key, jnp.log(jnp.maximum(weights, 1e-30)))
    return jnp.where(jnp.any(weights > 0, axis=-1), choice, UNIFORM).astype(jnp.int32)

  def _finish_episodes(self, state: SchedulerState, ends: jax.Array) -> SchedulerState:
    k_tasks, h_segments, p = self.num_tasks, self.num_segments, self.num_prefixes
    num_envs = ends.shape[0]
    seg_index = jnp.arange(h_segments)
    # Mean reward per step from the start of segment h to the episode's end.
    to_go = jnp.flip(jnp.cumsum(jnp.flip(state.segment_returns, 1), axis=1), 1)  # [N, H, K]
    steps_to_go = state.step[:, None] - seg_index[None] * self.switch_every  # [N, H]
    value = to_go / jnp.maximum(steps_to_go, 1)[..., None]
    reached = (ends[:, None] & (seg_index[None] <= state.segment[:, None]) &
               (state.history >= 0))  # [N, H]

    q_table = state.q_table
    if self.kind != "uniform":
      codes = jnp.stack([self.prefix_code(state.history, jnp.full((num_envs,), h, jnp.int32))
                         for h in range(h_segments)], axis=1)  # [N, H]
      table_tasks = (jnp.arange(k_tasks) if self.kind == "sacq_improved" else
                     jnp.array([self.main_task]))  # [J]
      tables = jnp.arange(table_tasks.shape[0])
      choice = jnp.maximum(state.history, 0)
      flat = (((tables[None, None, :] * h_segments + seg_index[None, :, None]) * p +
               codes[..., None]) * k_tasks + choice[..., None])  # [N, H, J]
      values = value[..., table_tasks]  # [N, H, J]
      weight = jnp.broadcast_to(reached[..., None], flat.shape).astype(jnp.float32)
      size = q_table.size
      sums = jnp.zeros((size,), jnp.float32).at[flat.reshape(-1)].add(
          (values * weight).reshape(-1))
      counts = jnp.zeros((size,), jnp.float32).at[flat.reshape(-1)].add(weight.reshape(-1))
      mean = sums / jnp.maximum(counts, 1.0)
      rate = 1.0 - jnp.power(1.0 - self.table_lr, counts)
      q_flat = q_table.reshape(-1)
      q_table = (q_flat + rate * (mean - q_flat)).reshape(q_table.shape)

    # Per-episode mean reward of every task (any intention), averaged over ended envs.
    episode_mean = jnp.sum(state.segment_returns, axis=1) / jnp.maximum(state.step, 1)[:, None]
    num_ended = jnp.sum(ends)
    batch_mean = jnp.sum(jnp.where(ends[:, None], episode_mean, 0.0), 0) / jnp.maximum(
        num_ended, 1)
    first = state.episodes == 0
    fast = jnp.where(first, batch_mean,
                     state.reward_fast + self.gain_fast_rate * (batch_mean - state.reward_fast))
    slow = jnp.where(first, batch_mean,
                     state.reward_slow + self.gain_slow_rate * (batch_mean - state.reward_slow))
    return state.replace(q_table=q_table, reward_fast=fast, reward_slow=slow,
                         episodes=state.episodes + num_ended)

  def metrics(self, state: SchedulerState) -> Dict[str, jax.Array]:
    return {
        "intention_fraction": jnp.mean(jax.nn.one_hot(state.intention, self.num_tasks), axis=0),
        "main_reward_seen": state.main_reward_seen.astype(jnp.float32),
        "stand_in_uniform_fraction": jnp.mean((state.stand_in == UNIFORM).astype(jnp.float32)),
    }


def make_scheduler(config: Config, num_tasks: int, main_task: int,
                   episode_length: int) -> Scheduler:
  return Scheduler(
      kind=config.scheduler, num_tasks=num_tasks, main_task=main_task,
      episode_length=episode_length, switch_every=config.switch_every,
      temperature=config.scheduler_temperature, table_lr=config.scheduler_table_lr,
      prefix_length=config.scheduler_prefix_length,
      max_table_entries=config.scheduler_max_table_entries,
      reward_seen_threshold=config.reward_seen_threshold, gain_fast_rate=config.gain_fast_rate,
      gain_slow_rate=config.gain_slow_rate, executed_rate=config.executed_rate,
      main_task_fraction=config.main_task_fraction)


def decode_prefix(code: int, length: int, num_tasks: int) -> Tuple[int, ...]:
  """Inverse of Scheduler.prefix_code for one env: the intentions before a segment, oldest
  first (digit i of `code` in base K + 1 is the intention i + 1 segments back, plus one; 0 is
  "no segment there")."""
  back = []
  for _ in range(length):
    code, digit = divmod(code, num_tasks + 1)
    back.append(digit - 1)
  return tuple(t for t in reversed(back) if t >= 0)


def describe_table(q_table, table: int, num_tasks: int, history_length: int,
                   top: int = 5) -> List[Dict[str, object]]:
  """The visited entries of one SAC-Q table f32[J, H, P, K], segment by segment.

  Per segment h: for each prefix (the intentions run before h) whose row was ever updated
  (any non-zero value), its values per next intention, best first; at most `top` rows per
  segment, by their best value. Values are the table's estimates of the stand-in task's mean
  reward per step over the rest of the episode.
  """
  q = np.asarray(q_table)[table]  # [H, P, K]
  out = []
  for h in range(q.shape[0]):
    rows = [(int(p), q[h, p]) for p in range(q.shape[1]) if np.any(q[h, p] != 0)]
    rows.sort(key=lambda r: -float(np.max(r[1])))
    for code, values in rows[:top]:
      prefix = decode_prefix(code, min(h, history_length), num_tasks)
      order = np.argsort(-values)
      out.append({"segment": h, "prefix": list(prefix),
                  "values": {int(k): float(values[k]) for k in order},
                  "best_next": int(order[0])})
  return out
