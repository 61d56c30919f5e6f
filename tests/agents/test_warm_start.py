"""Warm starts carry what a run learned (params, duals, normaliser, scheduler tables, counters)."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from repmatters.agents import experiment
from repmatters.agents import runner
from repmatters.agents import train as train_lib
from repmatters.agents import warm_start
from repmatters.agents.checkpoint import Checkpointer
from repmatters.agents.config import Config
from repmatters.agents.point_mass import PointMass

TINY = Config(policy_torso_size=16, policy_head_size=16, critic_torso_size=16,
              critic_head_size=16, num_envs=4, unroll_length=4, updates_per_iteration=2,
              iterations_per_chunk=3, batch_size=4, num_samples=4, replay_capacity=256,
              min_replay_steps=16, switch_every=4, scheduler="sacq_improved")
SPEC_OVERRIDES = ["policy_torso_size=16", "policy_head_size=16", "critic_torso_size=16",
                  "critic_head_size=16", "batch_size=8", "num_samples=4", "unroll_length=4",
                  "iterations_per_chunk=4", "updates_per_iteration=2", "min_replay_steps=32",
                  "replay_capacity=256", "switch_every=4"]


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
  """A tiny point-mass run of two chunks, checkpointed: (trainer, state, workdir, warm start)."""
  tmp_path = tmp_path_factory.mktemp("warm")
  trainer = train_lib.make_train(TINY, PointMass(episode_length=8))
  state, _ = trainer.chunk(trainer.init(jax.random.PRNGKey(3)))
  state, _ = trainer.chunk(state)
  workdir = tmp_path / "run"
  ckpt = Checkpointer(str(workdir / "checkpoints"), save_replay=False)
  ckpt.save(int(state.env_steps), state, {"wall_clock_s": 12.5,
                                          "task_names": list(trainer.task_names)})
  ckpt.close()
  path = str(tmp_path / "ws.npz")
  info = warm_start.export(str(workdir), path)
  return trainer, state, path, info


def _leaves_close(a, b, rtol):
  for x, y in zip(jax.tree.leaves(a), jax.tree.leaves(b)):
    np.testing.assert_allclose(np.asarray(x, np.float64), np.asarray(y, np.float64),
                               rtol=rtol, atol=1e-6)


def test_export_then_apply_takes_what_was_learned_and_keeps_the_rest_fresh(trained):
  trainer, run_state, path, info = trained
  assert info["env_steps"] == int(run_state.env_steps) and info["wall_clock_s"] == 12.5
  assert info["task_names"] == list(trainer.task_names)
  arrays, _ = warm_start.read(path)
  # The weights travel as float16 (they fit it); counters and tables as they were.
  weights = [k for k in arrays if k.startswith(("learner/policy_params", "learner/critic_params"))]
  assert weights and all(arrays[k].dtype == np.float16 for k in weights)
  assert not any(k.startswith(("replay", "env_state", "learner/policy_opt_state",
                               "learner/target_", "scheduler/history")) for k in arrays)

  fresh = trainer.init(jax.random.PRNGKey(9))
  state, meta = warm_start.apply(fresh, path)
  assert meta["env_steps"] == int(run_state.env_steps)
  learner, want = state.learner, run_state.learner
  # Params within float16's rounding; the targets start at the params.
  _leaves_close(learner.policy_params, want.policy_params, rtol=1e-3)
  _leaves_close(learner.critic_params, want.critic_params, rtol=1e-3)
  _leaves_close(learner.target_policy_params, learner.policy_params, rtol=0)
  _leaves_close(learner.target_critic_params, learner.critic_params, rtol=0)
  # Duals, normaliser, counters and the scheduler's tables exactly.
  _leaves_close(learner.duals, want.duals, rtol=0)
  _leaves_close(learner.normalizer, want.normalizer, rtol=0)
  assert int(learner.num_updates) == int(want.num_updates) > 0
  assert int(state.env_steps) == int(run_state.env_steps)
  assert int(state.iterations) == int(run_state.iterations)
  np.testing.assert_array_equal(state.scheduler.q_table, run_state.scheduler.q_table)
  np.testing.assert_array_equal(state.scheduler.reward_slow, run_state.scheduler.reward_slow)
  # Optimiser moments, replay, envs and per-env scheduler state are the fresh run's.
  _leaves_close(learner.policy_opt_state, fresh.learner.policy_opt_state, rtol=0)
  assert int(state.replay.size) == 0
  _leaves_close(state.env_state, fresh.env_state, rtol=0)
  np.testing.assert_array_equal(state.scheduler.history, fresh.scheduler.history)
  # And it trains on.
  after, _ = trainer.chunk(state)
  assert int(after.env_steps) > int(run_state.env_steps)
  assert np.isfinite(float(jnp.sum(jax.tree.leaves(after.learner.critic_params)[0])))


def _chunk_twice_compiles(trainer, state):
  """How many programs `trainer.chunk` holds after two chunks from `state` (which it donates)."""
  state, _ = trainer.chunk(state)
  trainer.chunk(state)
  return trainer.chunk._cache_size()  # pylint: disable=protected-access


def test_resumed_and_warm_started_chunks_compile_once(trained, tmp_path):
  """Placed states (runner.placed) run on the fresh state's program: the GPU runs of sessions
  41-46 compiled the chunk twice after a warm start (a second chunk of 19-22 s)."""
  _, run_state, path, _ = trained
  fresh = lambda: train_lib.make_train(TINY, PointMass(episode_length=8))
  trainer = fresh()
  assert _chunk_twice_compiles(trainer, trainer.init(jax.random.PRNGKey(9))) == 1
  warm = lambda trainer: warm_start.apply(trainer.init(jax.random.PRNGKey(9)), path)[0]
  trainer = fresh()
  assert _chunk_twice_compiles(trainer, warm(trainer)) == 2  # as the host made it: two programs
  trainer = fresh()
  assert _chunk_twice_compiles(trainer, runner.placed(warm(trainer), 1)) == 1
  # A checkpoint without its replay (the buffer comes back empty, made on the host).
  ckpt = Checkpointer(str(tmp_path / "ckpt"), save_replay=False)
  ckpt.save(int(run_state.env_steps), run_state, {})
  restored, _ = ckpt.restore(jax.eval_shape(trainer.init, jax.random.PRNGKey(0)))
  ckpt.close()
  trainer = fresh()
  assert _chunk_twice_compiles(trainer, runner.placed(restored, 1)) == 1


def test_apply_refuses_a_warm_start_of_another_network(trained, tmp_path):
  path = trained[2]
  wider = train_lib.make_train(dataclasses.replace(TINY, policy_torso_size=32),
                               PointMass(episode_length=8))
  with pytest.raises(ValueError, match="shape"):
    warm_start.apply(wider.init(jax.random.PRNGKey(0)), path)
  with pytest.raises(FileNotFoundError):
    warm_start.export(str(tmp_path / "empty"), str(tmp_path / "x.npz"))
  assert not (tmp_path / "empty").exists()  # nothing made on the way
  np.savez(tmp_path / "other.npz", a=np.zeros(2))
  with pytest.raises(ValueError, match="not a warm start"):
    warm_start.read(str(tmp_path / "other.npz"))


def test_run_training_starts_a_new_workdir_from_a_warm_start(tmp_path):
  spec = experiment.Spec(task="point_mass", num_envs=8, scheduler="sacq_improved",
                         episode_length=8, overrides=SPEC_OVERRIDES)
  per_chunk = 8 * 4 * 4
  first = str(tmp_path / "first")
  runner.run_training(spec, first, 2 * per_chunk, progress=False)
  path = str(tmp_path / "ws.npz")
  info = warm_start.export(first, path)
  assert info["env_steps"] == 2 * per_chunk
  second = str(tmp_path / "second")
  out = runner.run_training(spec, second, 3 * per_chunk, progress=False, warm_start=path)
  # One more chunk, counted on from the warm start's env steps.
  assert out["env_steps"] == 3 * per_chunk and out["chunks_run"] == 1, out
  assert out["wall_clock_s"] >= info["wall_clock_s"]
  with pytest.raises(FileNotFoundError):
    runner.run_training(spec, str(tmp_path / "third"), per_chunk, progress=False,
                        warm_start=str(tmp_path / "missing.npz"))


def test_read_refuses_a_file_that_is_not_a_warm_start(trained, tmp_path):
  _, _, path, _ = trained
  spec = tmp_path / "experiment.json"
  spec.write_text('{"task": "point_mass"}')
  single = tmp_path / "one.npy"
  np.save(single, np.zeros(3))
  other = tmp_path / "other.npz"
  np.savez(other, x=np.zeros(3))
  for bad in (spec, single, other):
    with pytest.raises(ValueError, match="is not a warm start: --warm_start takes the .npz "
                       "that experiments/export_warm_start.py writes"):
      warm_start.read(str(bad))
  with pytest.raises(FileNotFoundError):
    warm_start.read(str(tmp_path / "missing.npz"))
  assert warm_start.read(path)[1]["format"] == warm_start.FORMAT


def test_export_logs_no_metadata_warning(trained, tmp_path, caplog):
  """Reading the state item on its own has no item metadata file, as expected: no warning."""
  import logging  # pylint: disable=import-outside-toplevel
  _, _, path, info = trained
  caplog.set_level(logging.WARNING)
  warm_start.export(info["source"], str(tmp_path / "again.npz"))
  assert "Metadata file does not exist" not in caplog.text
  assert not logging.getLogger("absl").filters or not any(
      isinstance(f, warm_start._DropMessage)  # pylint: disable=protected-access
      for f in logging.getLogger("absl").filters)
