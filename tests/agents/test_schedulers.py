"""Scheduler state machines: segment switching, Q-table updates, SAC-Q and the improved rule."""

import dataclasses
import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from repmatters.agents import schedulers
from repmatters.agents.schedulers import UNIFORM, Scheduler, decode_prefix, describe_table


@functools.lru_cache(maxsize=None)
def _jitted_update(scheduler):
  return jax.jit(scheduler.update)


def _run(scheduler, state, rewards, done, seed=0):
  return _jitted_update(scheduler)(state, jax.random.PRNGKey(seed), rewards, done)


def test_uniform_switches_only_at_segment_starts_and_restarts_episodes():
  sched = Scheduler("uniform", num_tasks=3, main_task=2, episode_length=8, switch_every=2)
  assert sched.num_segments == 4
  n = 600
  state = sched.init(jax.random.PRNGKey(0), n)
  update = _jitted_update(sched)
  zeros = jnp.zeros((n, 3))
  intentions = [np.asarray(state.intention)]
  for t in range(1, 9):
    done = jnp.full((n,), 1.0 if t == 8 else 0.0)
    state = update(state, jax.random.PRNGKey(t), zeros, done)
    intentions.append(np.asarray(state.intention))
    if t < 8:
      assert np.all(np.asarray(state.segment) == t // 2)
  intentions = np.stack(intentions)  # [9, N]: intention for steps 0..8
  for t in (1, 3, 5, 7):  # inside a segment nothing changes
    np.testing.assert_array_equal(intentions[t], intentions[t - 1])
  assert np.mean(intentions[2] != intentions[1]) > 0.5  # fresh draws at segment starts
  assert np.all(np.asarray(state.step) == 0) and np.all(np.asarray(state.segment) == 0)
  assert np.all(np.asarray(state.history)[:, 1:] == -1)
  fractions = np.bincount(intentions[:8].reshape(-1), minlength=3) / intentions[:8].size
  assert np.all(np.abs(fractions - 1 / 3) < 0.04), fractions


def test_prefix_codes():
  sched = Scheduler("sacq", num_tasks=3, main_task=2, episode_length=8, switch_every=2)
  assert sched.history_length == 3 and sched.num_prefixes == 64
  history = jnp.array([[0, 2, 1, -1]])
  codes = [int(sched.prefix_code(history, jnp.array([h]))[0]) for h in range(4)]
  assert codes == [0, 1, 3 + 1 * 4, 2 + 3 * 4 + 1 * 16]
  short = Scheduler("sacq", num_tasks=3, main_task=2, episode_length=8, switch_every=2,
                    prefix_length=1)
  assert [int(short.prefix_code(history, jnp.array([h]))[0]) for h in range(4)] == [0, 1, 3, 2]
  # decode_prefix inverts the code (intentions oldest first).
  for h in range(4):
    code = int(sched.prefix_code(history, jnp.array([h]))[0])
    assert decode_prefix(code, min(h, sched.history_length), 3) == tuple(history[0, :h].tolist())
  table = np.zeros((1, 4, 64, 3), np.float32)
  table[0, 0, 0] = [0.1, 0.3, 0.2]
  table[0, 2, 3 + 1 * 4] = [0.0, 0.0, 0.9]  # after intentions 0 then 2: task 2 best
  rows = describe_table(table, 0, 3, sched.history_length)
  assert [(r["segment"], r["prefix"], r["best_next"]) for r in rows] == [(0, [], 1), (2, [0, 2], 2)]
  assert list(rows[0]["values"]) == [1, 2, 0]
  # Too big a table shortens the history automatically.
  big = Scheduler("sacq_improved", num_tasks=32, main_task=0, episode_length=600,
                  switch_every=150, max_table_entries=1 << 22)
  assert big.history_length == 1


def test_sacq_table_update_by_hand_then_main_task_drives_new_episodes():
  sched = Scheduler("sacq", num_tasks=3, main_task=2, episode_length=4, switch_every=2,
                    table_lr=0.1, reward_seen_threshold=0.01)
  state = sched.init(jax.random.PRNGKey(0), 1)
  assert int(state.stand_in[0]) == UNIFORM  # no main reward seen yet
  state = state.replace(intention=jnp.array([0]), history=jnp.array([[0, -1]]))
  main_rewards = [0.0, 1.0, 1.0, 1.0]  # segment 0: 0 + 1, segment 1: 1 + 1
  for t, r in enumerate(main_rewards):
    done = jnp.array([1.0 if t == 3 else 0.0])
    state = _run(sched, state, jnp.array([[0.5, 0.5, r]]), done, seed=t)
    if t == 1:  # the scheduler picked segment 1; force it for the hand computation
      state = state.replace(intention=jnp.array([1]), history=jnp.array([[0, 1]]))
  table = np.asarray(state.q_table[0])  # [H, P, K]
  # h = 0, empty prefix, choice 0: mean main reward per step over both segments = 3 / 4.
  np.testing.assert_allclose(table[0, 0, 0], 0.1 * 0.75, rtol=1e-6)
  # h = 1, prefix (0,) -> code 1, choice 1: 2 / 2.
  np.testing.assert_allclose(table[1, 1, 1], 0.1 * 1.0, rtol=1e-6)
  assert np.count_nonzero(table) == 2
  assert bool(state.main_reward_seen)
  assert int(state.stand_in[0]) == 2  # the new episode is driven by the main task's table


def test_same_entry_hit_by_several_envs_moves_like_sequential_updates():
  sched = Scheduler("sacq", num_tasks=2, main_task=1, episode_length=2, switch_every=2,
                    table_lr=0.1)
  state = sched.init(jax.random.PRNGKey(0), 2)
  state = state.replace(intention=jnp.array([0, 0]), history=jnp.array([[0], [0]]))
  state = _run(sched, state, jnp.array([[0.0, 0.2], [0.0, 0.6]]), jnp.zeros(2))
  state = _run(sched, state, jnp.array([[0.0, 0.2], [0.0, 0.6]]), jnp.ones(2), seed=1)
  np.testing.assert_allclose(state.q_table[0, 0, 0, 0], (1 - 0.9**2) * 0.4, rtol=1e-5)


def test_sacq_choices_follow_the_softmax_of_the_table():
  sched = Scheduler("sacq", num_tasks=3, main_task=2, episode_length=8, switch_every=2,
                    temperature=0.1)
  n = 2000
  state = sched.init(jax.random.PRNGKey(0), n)
  table = state.q_table.at[0, 0, 0, 1].set(1.0).at[0, 0, 0, 0].set(0.1)
  state = state.replace(q_table=table, main_reward_seen=jnp.array(True))
  started = sched._start_episodes(state, jax.random.PRNGKey(1), jnp.ones((n,), bool))
  counts = np.bincount(np.asarray(started.intention), minlength=3) / n
  logits = np.array([0.1, 1.0, 0.0]) / 0.1
  expected = np.exp(logits - logits.max()) / np.exp(logits - logits.max()).sum()
  np.testing.assert_allclose(counts, expected, atol=0.01)
  # Before any main reward SAC-Q is uniform, whatever the table says.
  uniform = sched._start_episodes(state.replace(main_reward_seen=jnp.array(False)),
                                  jax.random.PRNGKey(2), jnp.ones((n,), bool))
  counts = np.bincount(np.asarray(uniform.intention), minlength=3) / n
  assert np.all(np.abs(counts - 1 / 3) < 0.04)


def _improved(**kwargs):
  return Scheduler("sacq_improved", num_tasks=4, main_task=3, episode_length=8, switch_every=2,
                   **kwargs)


def test_improved_rule_excludes_unrewarded_solved_and_main_tasks():
  sched = _improved()
  state = sched.init(jax.random.PRNGKey(0), 3)
  state = state.replace(
      reward_seen=jnp.array([True, False, True, True]),
      executed_known=jnp.array([True, False, True, True]),
      executed_reward=jnp.array([0.5, 0.0, 0.5, 0.0]),
      reward_fast=jnp.array([0.4, 0.9, 0.2, 0.0]), reward_slow=jnp.array([0.1, 0.0, 0.1, 0.0]))
  first = jnp.array([[0.9, 0.0, 0.1, 0.0],  # task 0 already solved at the start
                     [0.1, 0.0, 0.9, 0.0],  # task 2 already solved at the start
                     [0.9, 0.0, 0.9, 0.0]])  # both solved: no candidate
  candidates = np.asarray(sched.stand_in_candidates(state, first))
  np.testing.assert_array_equal(candidates, [[False, False, True, False],
                                             [True, False, False, False],
                                             [False, False, False, False]])
  picks = np.asarray(sched.sample_stand_in(state, jax.random.PRNGKey(1), first))
  np.testing.assert_array_equal(picks, [2, 0, UNIFORM])


def test_improved_rule_samples_in_proportion_to_reward_gain():
  sched = _improved()
  n = 4000
  state = sched.init(jax.random.PRNGKey(0), n)
  state = state.replace(reward_seen=jnp.ones(4, bool), executed_known=jnp.zeros(4, bool),
                        reward_fast=jnp.array([0.4, 0.2, 0.5, 0.9]),
                        reward_slow=jnp.array([0.1, 0.1, 0.6, 0.0]))
  picks = np.asarray(sched.sample_stand_in(state, jax.random.PRNGKey(1), jnp.zeros((n, 4))))
  fractions = np.bincount(picks, minlength=4) / n
  # gains 0.3, 0.1, 0 (a drop), main excluded.
  np.testing.assert_allclose(fractions, [0.75, 0.25, 0.0, 0.0], atol=0.03)


def test_improved_episode_flow_uses_the_stand_in_table_until_the_main_reward():
  sched = _improved(temperature=0.05)
  n = 64
  state = sched.init(jax.random.PRNGKey(0), n)
  assert np.all(np.asarray(state.pending)) and np.all(np.asarray(state.stand_in) == UNIFORM)
  # Task 1 is the only eligible stand-in; its table strongly prefers intention 2 at h = 0.
  # Its policy usually collects 0.8 per step, above the 0.5 of the initial state.
  state = state.replace(reward_seen=jnp.array([False, True, False, False]),
                        executed_known=jnp.array([False, True, False, False]),
                        executed_reward=jnp.array([0.0, 0.8, 0.0, 0.0]),
                        q_table=state.q_table.at[1, 0, 0, 2].set(1.0))
  rewards = jnp.zeros((n, 4)).at[:, 1].set(0.5)
  state = _run(sched, state, rewards, jnp.zeros(n))
  assert not np.any(np.asarray(state.pending))
  np.testing.assert_array_equal(np.asarray(state.stand_in), 1)
  np.testing.assert_array_equal(np.asarray(state.intention), 2)
  np.testing.assert_array_equal(np.asarray(state.history)[:, 0], 2)
  # Finish the episode with a main-task reward: every table learns (hindsight), and new
  # episodes are driven by the main task.
  for t in range(2, 9):
    r = rewards.at[:, 3].set(1.0 if t == 8 else 0.0)
    state = _run(sched, state, r, jnp.full((n,), 1.0 if t == 8 else 0.0), seed=t)
  assert bool(state.main_reward_seen)
  np.testing.assert_array_equal(np.asarray(state.stand_in), 3)
  assert not np.any(np.asarray(state.pending))
  table = np.asarray(state.q_table)
  assert table[3, 0, 0, 2] > 0  # main task's table: h = 0, choice 2 led to main reward
  np.testing.assert_allclose(table[1, 0, 0, 2], 1.0 + (1 - 0.9**n) * (0.5 - 1.0), rtol=1e-4)
  # Gain statistics start at the first batch of episodes' mean reward.
  np.testing.assert_allclose(state.reward_fast, state.reward_slow)
  np.testing.assert_allclose(state.reward_fast[1], 0.5, rtol=1e-5)


def test_unknown_kind_is_rejected():
  with pytest.raises(ValueError):
    Scheduler("random", num_tasks=2, main_task=0, episode_length=4, switch_every=2)


@pytest.mark.parametrize("kind", ["uniform", "sacq", "sacq_improved"])
def test_main_task_fraction_pins_the_leading_envs_to_the_main_task(kind):
  sched = Scheduler(kind, num_tasks=3, main_task=1, episode_length=6, switch_every=2,
                    main_task_fraction=0.25)
  n = 64
  state = sched.init(jax.random.PRNGKey(0), n)
  np.testing.assert_array_equal(np.asarray(sched.pinned(n)), np.arange(n) < 16)
  rng = np.random.default_rng(0)
  seen_free = []
  for t in range(1, 19):
    rewards = jnp.asarray(rng.random((n, 3)), jnp.float32)
    done = jnp.full((n,), 1.0 if t % 6 == 0 else 0.0)
    state = _run(sched, state, rewards, done, seed=t)
    intention = np.asarray(state.intention)
    assert np.all(intention[:16] == 1), (t, intention[:16])
    assert np.all(np.asarray(state.history)[:16][np.asarray(state.history)[:16] >= 0] == 1)
    seen_free.append(intention[16:])
  assert len(np.unique(np.concatenate(seen_free))) == 3  # the other envs still explore


def test_main_task_fraction_out_of_range_is_rejected():
  with pytest.raises(ValueError, match="main_task_fraction"):
    Scheduler("uniform", num_tasks=3, main_task=1, episode_length=6, switch_every=2,
              main_task_fraction=1.5)


@pytest.mark.parametrize("kind", schedulers.KINDS)
def test_per_env_fields_are_exactly_those_with_a_leading_env_axis(kind):
  # sharding splits these along the env axis; checkpoint grafts and warm starts keep them fresh.
  num_envs = 7  # a size no global field has
  sched = Scheduler(kind, num_tasks=3, main_task=2, episode_length=8, switch_every=2)
  state = sched.init(jax.random.PRNGKey(0), num_envs)
  leading = {f.name for f in dataclasses.fields(state)
             if getattr(state, f.name).ndim and getattr(state, f.name).shape[0] == num_envs}
  assert leading == set(schedulers.PER_ENV_FIELDS)


@pytest.mark.parametrize("kind", ["uniform", "sacq", "sacq_improved"])
def test_plan_table_rates_the_plan_best_after_any_prefix(kind):
  sched = Scheduler(kind, num_tasks=3, main_task=2, episode_length=8, switch_every=2)
  table = sched.plan_table([1, 0])   # segments 2 and 3 keep the last intention, 0
  assert table.shape == (1, 4, sched.num_prefixes, 3) and table.dtype == np.float32
  for h, wanted in enumerate([1, 0, 0, 0]):
    assert np.all(np.argmax(table[0, h], axis=-1) == wanted)
    assert np.all(table[0, h].sum(axis=-1) == 1.0)   # one-hot: every row counts as visited


def test_plan_table_rejects_bad_plans():
  sched = Scheduler("sacq", num_tasks=3, main_task=2, episode_length=8, switch_every=2)
  with pytest.raises(ValueError, match="at least one"):
    sched.plan_table([])
  with pytest.raises(ValueError, match="longer than the episode's 4 segments"):
    sched.plan_table([0, 1, 2, 0, 1])
  with pytest.raises(ValueError, match=r"out of range \[0, 3\)"):
    sched.plan_table([0, 3])
