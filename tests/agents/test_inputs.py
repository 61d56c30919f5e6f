"""Observation pipelines (state, pixels, frozen embedding) and representation task rewards."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from repmatters.agents import experiment
from repmatters.agents import train as train_lib
from repmatters.agents.config import Config
from repmatters.agents.inputs import (RepresentationNotReady, feature_control_tasks,
                                      make_inputs)
from repmatters.agents.point_mass import PointMass

TINY = Config(policy_torso_size=8, policy_head_size=8, critic_torso_size=8, critic_head_size=8,
              conv_channels=(4, 4, 4), num_envs=2, unroll_length=2, updates_per_iteration=1,
              iterations_per_chunk=1, batch_size=2, num_samples=2, replay_capacity=64,
              min_replay_steps=18, switch_every=4)


def _trace(config, env, inputs=None):
  trainer = train_lib.make_train(config, env, inputs)
  abstract = jax.eval_shape(trainer.init, jax.random.PRNGKey(0))
  new_state, _ = jax.eval_shape(trainer.chunk, abstract)
  assert jax.tree.structure(new_state) == jax.tree.structure(abstract)
  return abstract


def test_pixel_inputs_store_uint8_images_and_proprio():
  abstract = _trace(TINY.replace(inputs="pixels"), PointMass(episode_length=8, image_size=16))
  images = abstract.replay.data["obs"]["images"]
  assert images.dtype == jnp.uint8 and images.shape[1:] == (2, 1, 16, 16, 3)
  assert set(abstract.replay.data["obs"]) == {"images", "proprio"}
  # Images are not normalised, proprioception is.
  assert set(abstract.learner.normalizer.mean) == {"proprio"}
  with pytest.raises(ValueError, match="cameras"):
    _trace(TINY.replace(inputs="pixels"), PointMass(episode_length=8))


def test_embedding_inputs_run_the_frozen_embed_at_acting_time():
  projection = jax.random.normal(jax.random.PRNGKey(0), (16 * 16 * 3, 6)) / 30.0
  embed = lambda obs: jnp.tanh(obs["images"].reshape(-1).astype(jnp.float32) @ projection)
  env = PointMass(episode_length=8, image_size=16)
  config = TINY.replace(inputs="embedding")
  abstract = _trace(config, env, make_inputs(config, env, embed=embed))
  assert set(abstract.replay.data["obs"]) == {"embedding", "proprio"}
  assert abstract.replay.data["obs"]["embedding"].shape[-1] == 6
  with pytest.raises(ValueError, match="embed"):
    make_inputs(config, env)


def test_feature_control_rewards_by_hand():
  env = PointMass(episode_length=8)
  z_of_state = lambda obs: obs["features"][:3]  # pretend the first 3 features are z
  tasks = feature_control_tasks(env, z_of_state, z_min=[-1.0, 0.0, 2.0], z_max=[1.0, 0.0, 4.0])
  # The constant dimension 1 gives no task; the main task comes first.
  assert tasks.names == ("reach", "z0_max", "z0_min", "z2_max", "z2_min")
  assert tasks.main_task == 0
  state = env.reset(jax.random.PRNGKey(0))
  state = state.replace(obs={"features": jnp.array([0.5, 7.0, 5.0, 0.0])},
                        rewards=jnp.array([0.1, 0.2, 1.0]))
  r = np.asarray(tasks.rewards(state))
  # z0 = 0.5 in [-1, 1]: max 1 - 0.5 / 2, min 1 - 1.5 / 2; z2 = 5 clipped to 4: max 1, min 0.
  np.testing.assert_allclose(r, [1.0, 0.75, 0.25, 1.0, 0.0], rtol=1e-6)
  abstract = _trace(TINY, env, make_inputs(TINY, env, tasks=tasks))
  assert abstract.replay.data["rewards"].shape[-1] == 5


def test_representation_inputs_without_a_checkpoint_say_what_is_missing(tmp_path):
  spec = experiment.Spec(task="point_mass", inputs="monet", representation_dir=str(tmp_path))
  with pytest.raises(FileNotFoundError, match="no checkpoint under"):
    experiment.build(spec)
  with pytest.raises(ValueError, match="representation_dir"):
    experiment.build(experiment.Spec(task="point_mass", inputs="monet"))


@pytest.mark.parametrize("name", ["colour_segmentation", "random_projection"])
def test_untrained_representation_inputs_need_no_directory(name):
  """The inputs sweep passes no --representation_dir for the untrained models (session 36's
  GPU study failed on that check)."""
  spec = experiment.Spec(task="point_mass", inputs=name, representation_size=2, image_size=16)
  config, env, inputs = experiment.build(spec)
  assert config.inputs == "embedding"
  state = env.reset(jax.random.PRNGKey(0))
  assert inputs.observe(state.obs)["embedding"].shape == (2,)


def test_generated_tasks_without_an_embedding_range_name_the_binary_that_writes_it(tmp_path):
  spec = experiment.Spec(task="point_mass", aux_tasks="random_projection",
                         representation_dir=str(tmp_path))
  with pytest.raises(RepresentationNotReady, match="embedding_range.py"):
    experiment.build(spec)


def test_aux_tasks_none_keeps_only_the_sparse_main_task():
  spec = experiment.Spec(task="point_mass", aux_tasks="none")
  assert not experiment.needs_cameras(spec)
  _, env, inputs = experiment.build(spec)
  assert inputs.task_names == ("reach",) and inputs.main_task == 0
  state = env.reset(jax.random.PRNGKey(0)).replace(rewards=jnp.array([0.3, 0.6, 1.0]))
  np.testing.assert_allclose(np.asarray(inputs.task_rewards(state)), [1.0])


def test_only_the_embedded_camera_is_rendered_for_representations():
  """Pixels see the camera a representation (inputs or generated tasks) embeds, camera 0."""
  spec = experiment.Spec(inputs="pixels")
  assert spec.cameras == ["front_left"]  # pinned in the spec, as push's layout
  assert experiment.spec_cameras(spec) == ("front_left",)
  # A pixel spec written before session 37 named none and saw three cameras: it still does.
  legacy = dict(spec.to_dict(), cameras=[])
  assert experiment.spec_cameras(experiment.Spec.from_dict(legacy)) == (
      "front_left", "front_right", "back_left")
  assert experiment.spec_cameras(experiment.Spec(inputs="pixels", cameras=["back_left"])) == (
      "back_left",)
  assert experiment.spec_cameras(experiment.Spec(inputs="monet")) == ("front_left",)
  assert experiment.spec_cameras(experiment.Spec(aux_tasks="colour_segmentation")) == (
      "front_left",)


def test_representation_dims_reach_inputs_and_generated_tasks(tmp_path):
  """--representation_dims picks those dims of the full embedding for inputs, and each gives a
  min and a max task (the range from the medium selection that holds them)."""
  spec = experiment.Spec(task="point_mass", inputs="colour_segmentation", image_size=16,
                         representation_dims=[3, 1, 2])
  experiment.check(spec)
  _, env, inputs = experiment.build(spec)
  state = env.reset(jax.random.PRNGKey(0))
  assert inputs.observe(state.obs)["embedding"].shape == (3,)
  ranges_dir = str(tmp_path)
  from repmatters.representations import ranges  # pylint: disable=import-outside-toplevel
  ranges.save_range(ranges_dir, "medium", [0.0] * 16, [1.0] * 16)
  spec = experiment.Spec(task="point_mass", aux_tasks="colour_segmentation", image_size=16,
                         representation_dir=ranges_dir, representation_dims=[3, 1])
  _, _, inputs = experiment.build(spec)
  assert len(inputs.task_names) == 2 * 2 + 1


@pytest.mark.parametrize("fields, match", [
    ({"inputs": "monet", "representation_dims": [1, 2], "representation_size": 2}, "pass one"),
    ({"representation_dims": [1, 2]}, "needs a representation"),
    ({"inputs": "monet", "representation_dims": [1, 1]}, "distinct"),
    ({"inputs": "monet", "representation_dims": [-1]}, "distinct"),
])
def test_bad_representation_dims_fail_the_spec_check(fields, match):
  with pytest.raises(ValueError, match=match):
    experiment.check(experiment.Spec(task="point_mass", **fields))


def test_feature_control_pays_nothing_where_a_dimension_is_undefined():
  env = PointMass(episode_length=8)
  # pretend features 2-3 say what is in view
  read = lambda obs: (obs["features"][:2], obs["features"][2:4] > 0)
  tasks = feature_control_tasks(env, read, z_min=[0.0, 0.0], z_max=[1.0, 1.0])
  state = env.reset(jax.random.PRNGKey(0)).replace(rewards=jnp.array([0.0, 0.0, 1.0]))
  state = state.replace(obs={"features": jnp.array([0.25, 0.0, 1.0, 0.0])})
  # z0 defined: max 0.25, min 0.75; z1 undefined (its 0 would pay its min task in full): 0, 0.
  np.testing.assert_allclose(np.asarray(tasks.rewards(state)), [1.0, 0.25, 0.75, 0.0, 0.0])



def test_feature_control_refuses_an_embed_that_gives_neither_z_nor_z_and_defined():
  env = PointMass(episode_length=8)
  tasks = feature_control_tasks(env, lambda obs: (obs["features"][:2],) * 3, [0.0, 0.0], [1.0, 1.0])
  with pytest.raises(ValueError, match="got a sequence of 3"):
    tasks.rewards(env.reset(jax.random.PRNGKey(0)))

def _colour_tasks(tmp_path, **fields):
  from repmatters.representations import ranges  # pylint: disable=import-outside-toplevel
  ranges.save_range(str(tmp_path), "small", [0.0, 0.0], [1.0, 1.0])
  spec = experiment.Spec(task="point_mass", aux_tasks="colour_segmentation", image_size=16,
                         representation_dir=str(tmp_path), representation_size=2, **fields)
  experiment.check(spec)
  return experiment.build(spec)


def test_aux_undefined_no_reward_zeroes_colour_tasks_with_the_colour_out_of_view(tmp_path):
  """Point mass images draw its target green: with the target in view both specs pay the same;
  on a frame without green, 'paper' pays the min tasks in full (z = 0) and 'no_reward' nothing."""
  _, env, paper = _colour_tasks(tmp_path)
  _, _, no_reward = _colour_tasks(tmp_path, aux_undefined="no_reward")
  state = env.reset(jax.random.PRNGKey(0))
  seen = np.asarray(paper.task_rewards(state))
  assert np.all(seen[1:] > 0) and np.all(seen[1:] < 1)  # the target's blob mid-image
  np.testing.assert_allclose(np.asarray(no_reward.task_rewards(state)), seen)
  blank = state.replace(obs=dict(state.obs, images=jnp.zeros_like(state.obs["images"])))
  np.testing.assert_allclose(np.asarray(paper.task_rewards(blank))[1:], [0.0, 1.0, 0.0, 1.0])
  np.testing.assert_allclose(np.asarray(no_reward.task_rewards(blank))[1:], 0.0)
  both = jax.vmap(no_reward.tasks.from_embedding)(
      no_reward.embed_worlds(0)(jax.tree.map(lambda x: x[None], blank.obs)),
      jax.tree.map(lambda x: x[None], blank))
  np.testing.assert_allclose(np.asarray(both)[0, 1:], 0.0)  # the split path as the trainer's


def test_no_reward_reads_defined_inside_the_bounded_encode_batch(tmp_path):
  """The trainer's split path: the reading (z, defined) of 3 worlds taken 1 at a time (lax.map)
  is the vmapped one, and the rewards from it match task_rewards world by world."""
  _, env, no_reward = _colour_tasks(tmp_path, aux_undefined="no_reward")
  state = env.reset(jax.random.PRNGKey(0))
  blank = state.replace(obs=dict(state.obs, images=jnp.zeros_like(state.obs["images"])))
  worlds = jax.tree.map(lambda *x: jnp.stack(x), state, blank, state)  # [3, ...]
  z, defined = no_reward.embed_worlds(1)(worlds.obs)  # bounded: one world's frame at a time
  z_all, defined_all = no_reward.embed_worlds(0)(worlds.obs)
  np.testing.assert_allclose(np.asarray(z), np.asarray(z_all))
  np.testing.assert_array_equal(np.asarray(defined), [[True, True], [False, False], [True, True]])
  np.testing.assert_array_equal(np.asarray(defined), np.asarray(defined_all))
  split = no_reward.task_rewards_worlds(1)(worlds)  # [3, K]
  one_by_one = np.stack([np.asarray(no_reward.task_rewards(s)) for s in (state, blank, state)])
  np.testing.assert_allclose(np.asarray(split), one_by_one, rtol=1e-6)
  np.testing.assert_allclose(np.asarray(split)[1, 1:], 0.0)


@pytest.mark.parametrize("fields, match", [
    ({"aux_undefined": "zero"}, "choose one of paper, no_reward"),
    ({"aux_undefined": "no_reward"}, "needs --aux_tasks"),
    ({"aux_undefined": "no_reward", "aux_tasks": "none"}, "needs --aux_tasks"),
])
def test_bad_aux_undefined_fails_the_spec_check(fields, match):
  with pytest.raises(ValueError, match=match):
    experiment.check(experiment.Spec(task="point_mass", **fields))


def test_aux_undefined_no_reward_refuses_a_model_that_marks_nothing(tmp_path):
  from repmatters.representations import ranges  # pylint: disable=import-outside-toplevel
  ranges.save_range(str(tmp_path), "small", [-1.0, -1.0], [1.0, 1.0])
  spec = experiment.Spec(task="point_mass", aux_tasks="random_projection", image_size=16,
                         representation_dir=str(tmp_path), representation_size=2,
                         aux_undefined="no_reward")
  with pytest.raises(ValueError, match="nothing to pay 0 for"):
    experiment.build(spec)
