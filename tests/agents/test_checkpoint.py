"""Checkpoints restore the exact training state: a resumed chunk equals an uninterrupted one."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from flax import struct

from repmatters.agents import train as train_lib
from repmatters.agents.checkpoint import Checkpointer
from repmatters.agents.config import Config
from repmatters.agents.point_mass import PointMass

TINY = Config(policy_torso_size=16, policy_head_size=16, critic_torso_size=16,
              critic_head_size=16, num_envs=4, unroll_length=4, updates_per_iteration=2,
              iterations_per_chunk=3, batch_size=4, num_samples=4, replay_capacity=256,
              min_replay_steps=16, switch_every=4, scheduler="sacq_improved")


def _assert_trees_equal(a, b):
  leaves_a, leaves_b = jax.tree.leaves(a), jax.tree.leaves(b)
  assert len(leaves_a) == len(leaves_b)
  for x, y in zip(leaves_a, leaves_b):
    np.testing.assert_array_equal(np.asarray(x), np.asarray(y))


def test_restored_state_continues_exactly(tmp_path):
  trainer = train_lib.make_train(TINY, PointMass(episode_length=8))
  key = jax.random.PRNGKey(3)
  state, _ = trainer.chunk(trainer.init(key))
  assert int(state.learner.num_updates) > 0
  kept = jax.tree.map(jnp.copy, state)
  ckpt = Checkpointer(str(tmp_path / "ckpt"))
  ckpt.save(int(state.env_steps), state, {"note": "test", "env_steps": int(state.env_steps)})
  assert ckpt.latest_step() == int(kept.env_steps)
  restored, meta = ckpt.restore(jax.eval_shape(trainer.init, key))
  assert meta["note"] == "test"
  _assert_trees_equal(restored, kept)
  policy, _ = ckpt.restore_policy({"policy_params": kept.learner.policy_params,
                                   "normalizer": kept.learner.normalizer})
  _assert_trees_equal(policy["policy_params"], kept.learner.policy_params)
  # The scheduler item alone (what evaluate.py --scheduled reads, not the replay).
  sched = ckpt.restore_scheduler()
  np.testing.assert_array_equal(sched["q_table"], np.asarray(kept.scheduler.q_table))
  np.testing.assert_array_equal(sched["history"], np.asarray(kept.scheduler.history))
  ckpt.close()
  # The resumed chunk and the uninterrupted one agree to the bit.
  resumed, metrics_resumed = trainer.chunk(restored)
  straight, metrics_straight = trainer.chunk(kept)
  _assert_trees_equal(resumed, straight)
  _assert_trees_equal(metrics_resumed, metrics_straight)

  # Without replay contents: everything else restored, the replay restarts empty.
  light = Checkpointer(str(tmp_path / "light"), save_replay=False)
  light.save(1, straight, {})
  restored, _ = light.restore(jax.eval_shape(trainer.init, key))
  light.close()
  assert int(restored.replay.size) == 0
  assert restored.replay.data["obs"]["features"].shape == straight.replay.data["obs"][
      "features"].shape
  _assert_trees_equal(restored.learner, straight.learner)
  _assert_trees_equal(restored.scheduler, straight.scheduler)


def test_scheduler_of_a_checkpoint_without_its_own_item(tmp_path):
  """Checkpoints written before the 'scheduler' item existed: read from the whole state."""
  import shutil  # pylint: disable=import-outside-toplevel
  trainer = train_lib.make_train(TINY, PointMass(episode_length=8))
  state = trainer.init(jax.random.PRNGKey(4))
  state = state.replace(scheduler=state.scheduler.replace(
      q_table=jnp.arange(state.scheduler.q_table.size, dtype=jnp.float32).reshape(
          state.scheduler.q_table.shape)))
  ckpt = Checkpointer(str(tmp_path / "old"), save_replay=False)
  ckpt.save(7, state, {})
  shutil.rmtree(tmp_path / "old" / "7" / "scheduler")
  np.testing.assert_array_equal(ckpt.restore_scheduler()["q_table"],
                                np.asarray(state.scheduler.q_table))
  ckpt.close()


@struct.dataclass
class _WithKey:
  key: jax.Array
  value: jax.Array


def test_typed_prng_keys_round_trip(tmp_path):
  tree = _WithKey(key=jax.random.key(5), value=jnp.arange(3.0))
  ckpt = Checkpointer(str(tmp_path / "keys"))
  ckpt.save(0, tree, {})
  restored, _ = ckpt.restore(tree)
  ckpt.close()
  assert jax.dtypes.issubdtype(restored.key.dtype, jax.dtypes.prng_key)
  np.testing.assert_array_equal(jax.random.key_data(restored.key), jax.random.key_data(tree.key))
  np.testing.assert_array_equal(restored.value, tree.value)


def test_zero_size_leaves_and_keys_round_trip(tmp_path):
  """MJX data has zero-size fields (e.g. `act` without activations): they must round-trip."""
  from repmatters.agents.checkpoint import Checkpointer  # pylint: disable=import-outside-toplevel
  tree = {"act": jnp.zeros((4, 0)), "qpos": jnp.arange(6.0).reshape(2, 3),
          "key": jax.random.key(3), "count": jnp.int32(7)}
  ckpt = Checkpointer(str(tmp_path / "ckpt"))
  ckpt.save(1, tree, {"note": "zero-size"})
  restored, meta = ckpt.restore(tree)
  assert restored["act"].shape == (4, 0)
  np.testing.assert_array_equal(restored["qpos"], tree["qpos"])
  np.testing.assert_array_equal(jax.random.key_data(restored["key"]),
                                jax.random.key_data(tree["key"]))
  assert int(restored["count"]) == 7 and meta["note"] == "zero-size"
  ckpt.close()


def test_resume_when_the_env_state_changed_structure(tmp_path):
  """A checkpoint whose env state has another structure (as MuJoCo Warp's vs MJX-JAX's data)
  resumes with everything else restored and the envs on new episodes."""
  from repmatters.agents import runner  # pylint: disable=import-outside-toplevel
  trainer = train_lib.make_train(TINY, PointMass(episode_length=8))
  key = jax.random.PRNGKey(3)
  state, _ = trainer.chunk(trainer.init(key))
  ckpt = Checkpointer(str(tmp_path / "ckpt"))
  ckpt.save(int(state.env_steps), state, {"env_steps": int(state.env_steps)})

  class OtherBackend:  # the same learner; env states carry one more field
    def __init__(self, inner):
      self.inner = inner

    def init(self, k):
      s = self.inner.init(k)
      return s.replace(env_state={"inner": s.env_state, "token": jnp.zeros((4,), jnp.int32)})

  restored, meta = runner._restore(ckpt, OtherBackend(trainer), key)  # pylint: disable=protected-access
  assert meta["env_steps"] == int(state.env_steps)
  _assert_trees_equal(restored.learner, state.learner)
  _assert_trees_equal(restored.replay, state.replay)
  _assert_trees_equal(restored.scheduler.q_table, state.scheduler.q_table)
  assert int(restored.env_steps) == int(state.env_steps)
  assert int(restored.iterations) == int(state.iterations)
  # Per-env state is the fresh one: new episodes at step 0.
  fresh = OtherBackend(trainer).init(key)
  _assert_trees_equal(restored.env_state, fresh.env_state)
  _assert_trees_equal(restored.scheduler.step, fresh.scheduler.step)
  _assert_trees_equal(restored.episodes, fresh.episodes)

  # A mismatch outside the env state is not papered over.
  class OtherLearner(OtherBackend):
    def init(self, k):
      s = self.inner.init(k)
      return s.replace(iterations=jnp.zeros((2,), jnp.int32))

  with pytest.raises(Exception):
    runner._restore(ckpt, OtherLearner(trainer), key)  # pylint: disable=protected-access
  ckpt.close()
