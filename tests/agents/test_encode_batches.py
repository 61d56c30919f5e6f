"""A frozen representation embeds many worlds in bounded batches (Config.encode_batch_size)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from repmatters import representations
from repmatters.agents import train as train_lib
from repmatters.agents.config import Config
from repmatters.agents.inputs import feature_control_tasks, make_inputs, map_worlds
from repmatters.agents.point_mass import PointMass

TINY = Config(policy_torso_size=8, policy_head_size=8, critic_torso_size=8, critic_head_size=8,
              num_envs=6, unroll_length=2, updates_per_iteration=1, iterations_per_chunk=1,
              batch_size=2, num_samples=2, replay_capacity=64, min_replay_steps=18, switch_every=4)


def _wide(x):  # f32[64] -> f32[]
  return jnp.tanh(jnp.outer(x, jnp.arange(16.0))).sum()


def test_map_worlds_equals_vmap_with_a_remainder_and_leaves_small_batches_alone():
  xs = jax.random.normal(jax.random.PRNGKey(0), (7, 64))
  expected = jax.vmap(_wide)(xs)
  for batch_size in (0, 2, 3, 7, 16):
    np.testing.assert_allclose(map_worlds(_wide, batch_size)(xs), expected, rtol=1e-6)
  # At most batch_size worlds: the plain vmap, no scan in the program.
  assert "scan" not in str(jax.make_jaxpr(map_worlds(_wide, 7))(xs))
  assert "scan" not in str(jax.make_jaxpr(map_worlds(_wide, 0))(xs))
  assert "scan" in str(jax.make_jaxpr(map_worlds(_wide, 2))(xs))


def test_map_worlds_bounds_an_encoders_memory():
  rep = representations.make("beta_vae_entangled", size="full", image_size=16)
  params = rep.init(jax.random.PRNGKey(0), jnp.zeros((1, 16, 16, 3), jnp.uint8))
  embed = lambda image: rep.encode(params, image[None])[0]
  images = jax.ShapeDtypeStruct((32, 16, 16, 3), jnp.uint8)
  temp = lambda f: jax.jit(f).lower(images).compile().memory_analysis().temp_size_in_bytes
  whole, batched = temp(map_worlds(embed, 0)), temp(map_worlds(embed, 4))
  # The conv activations of 32 frames at once against 4 at a time (CPU: 360 KB and 45 KB).
  assert 0 < batched * 4 < whole, (batched, whole)


def _embed(obs):
  return jnp.tanh(obs["images"].reshape(-1).astype(jnp.float32)[:6] / 64.0)


def test_embedding_inputs_observe_in_batches_as_all_at_once():
  env = PointMass(episode_length=8, image_size=8)
  states = jax.vmap(env.reset)(jax.random.split(jax.random.PRNGKey(1), 6))
  config = TINY.replace(inputs="embedding")
  inputs = make_inputs(config, env, embed=_embed)
  assert inputs.observe_encodes and not make_inputs(TINY, env).observe_encodes
  whole = inputs.observe_worlds(0)(states.obs)
  batched = inputs.observe_worlds(4)(states.obs)
  assert "scan" in str(jax.make_jaxpr(inputs.observe_worlds(4))(states.obs))
  jax.tree.map(lambda a, b: np.testing.assert_allclose(a, b, rtol=1e-6), whole, batched)


def test_generated_task_rewards_in_batches_match_one_world_at_a_time():
  env = PointMass(episode_length=8, image_size=8)
  states = jax.vmap(env.reset)(jax.random.split(jax.random.PRNGKey(2), 5))
  tasks = feature_control_tasks(env, _embed, z_min=[-1.0] * 6, z_max=[1.0] * 6)
  inputs = make_inputs(TINY, env, tasks=tasks)
  by_hand = np.stack([np.asarray(tasks.rewards(jax.tree.map(lambda x: x[i], states)))
                      for i in range(5)])
  assert by_hand.shape == (5, 13)
  for batch_size in (0, 2):
    np.testing.assert_allclose(inputs.task_rewards_worlds(batch_size)(states), by_hand, rtol=1e-6)


def test_a_trainer_with_batched_encoding_trains_as_one_that_encodes_all_at_once():
  env = PointMass(episode_length=8, image_size=8)
  states = []
  for batch_size in (4, 0):
    # Six iterations of 2 steps per env: the learner starts once 9 (a sequence) are stored.
    config = TINY.replace(inputs="embedding", encode_batch_size=batch_size, iterations_per_chunk=6)
    trainer = train_lib.make_train(config, env, make_inputs(config, env, embed=_embed))
    state, _ = trainer.chunk(trainer.init(jax.random.PRNGKey(0)))
    states.append(state)
    assert int(np.asarray(state.env_steps)) == 72
  batched, whole = states
  assert batched.replay.data["obs"]["embedding"].shape[1:] == (6, 6)
  np.testing.assert_allclose(batched.replay.data["obs"]["embedding"],
                             whole.replay.data["obs"]["embedding"], rtol=1e-6)
  # The learner updated on the same data: its state (params, duals, optimiser) agrees.
  assert int(np.asarray(batched.learner.num_updates)) > 0
  jax.tree.map(lambda a, b: np.testing.assert_allclose(a, b, rtol=1e-5, atol=1e-6),
               batched.learner, whole.learner)


def test_a_negative_encode_batch_size_is_refused():
  with pytest.raises(ValueError, match="encode_batch_size=-1 must be >= 0"):
    TINY.replace(encode_batch_size=-1).validate()
