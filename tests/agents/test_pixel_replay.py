"""Pixel agents on the Sawyer cell store the qpos and re-render their cameras when they read it."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from repmatters import sim
from repmatters.agents import experiment
from repmatters.agents import train as train_lib
from repmatters.agents.config import Config

TINY = Config(policy_torso_size=8, policy_head_size=8, critic_torso_size=8, critic_head_size=8,
              conv_channels=(4, 4, 4), num_envs=2, unroll_length=2, updates_per_iteration=1,
              iterations_per_chunk=1, batch_size=2, num_samples=2, replay_capacity=64,
              min_replay_steps=18, switch_every=4, inputs="pixels")


def test_stored_qpos_renders_the_frames_the_env_rendered():
  spec = experiment.Spec(task="lift", inputs="pixels", physics="jax", image_size=16)
  _, env, inputs = experiment.build(spec)
  state = jax.jit(env.reset)(jax.random.PRNGKey(0))
  assert "images" not in state.obs  # the env renders none: the agent renders them from the qpos
  stored = jax.jit(inputs.observe)(state.obs)
  assert set(stored) == {"qpos", "proprio"} and stored["qpos"].shape == (env.mj_model.nq,)
  seen = jax.jit(inputs.network_obs)(stored)
  assert set(seen) == {"images", "proprio"}
  np.testing.assert_array_equal(seen["proprio"], state.obs["proprio"])
  # The frames the same env renders when it does not observe its qpos (same reset key).
  reference = sim.make_env("lift", cameras=env.cameras, image_size=16, impl="jax")
  rendered = np.asarray(jax.jit(reference.reset)(jax.random.PRNGKey(0)).obs["images"])
  images = np.asarray(seen["images"])
  assert images.shape == rendered.shape == (1, 16, 16, 3) and images.dtype == np.uint8  # front_left
  # The same renderer on the same poses: at most a few edge pixels differ (after reset the env's
  # poses come from its last physics substep, these from the kinematics of the stored qpos).
  differ = np.any(images != rendered, axis=-1)
  assert differ.mean() < 0.01, differ.mean()
  # A NaN step's zeroed observation reads as black images, as the env renders them.
  blank = jax.jit(inputs.network_obs)(jax.tree.map(jnp.zeros_like, stored))
  assert not np.any(np.asarray(blank["images"]))


def test_the_pixel_replay_keeps_qpos_not_images():
  spec = experiment.Spec(task="lift", inputs="pixels", physics="jax", image_size=16)
  _, env, inputs = experiment.build(spec)
  trainer = train_lib.make_train(TINY, env, inputs)
  abstract = jax.eval_shape(trainer.init, jax.random.PRNGKey(0))
  stored = abstract.replay.data["obs"]
  assert set(stored) == {"qpos", "proprio"}
  assert stored["qpos"].shape[-1] == env.mj_model.nq
  # The networks were built for the images they read: the pixel torso's conv kernels exist.
  paths = [jax.tree_util.keystr(p) for p, _ in
           jax.tree_util.tree_flatten_with_path(abstract.learner.policy_params)[0]]
  assert any("Conv" in p for p in paths), paths
  assert set(abstract.learner.normalizer.mean) == {"proprio"}
  new_state, _ = jax.eval_shape(trainer.chunk, abstract)
  assert jax.tree.structure(new_state) == jax.tree.structure(abstract)


def test_a_qpos_observer_needs_the_jax_renderer():
  with pytest.raises(ValueError, match="jax renderer"):
    sim.make_env("lift", cameras=("front_left",), image_size=16, impl="jax",
                 render_backend="warp", observe_qpos=True)


def test_a_pixel_agents_evaluation_frames_come_from_its_decoder():
  # The env of a pixel agent renders no images; the GIF frames are those the policy saw.
  spec = experiment.Spec(task="lift", inputs="pixels", physics="jax", image_size=16,
                         episode_length=3)
  _, env, inputs = experiment.build(spec)
  trainer = train_lib.make_train(TINY, env, inputs)
  state = trainer.init(jax.random.PRNGKey(0))
  out = trainer.evaluate(state.learner.policy_params, state.learner.normalizer,
                         jax.random.PRNGKey(1), 1, tasks=(inputs.main_task,),
                         record_frames=True)
  frames = np.asarray(out["frames"])
  assert frames.shape == (3, 1, 16, 16, 3) and frames.dtype == np.uint8, frames.shape
  assert frames.std() > 0  # a rendered scene, not blank images
