"""Shapes and invariants of the multi-task networks and the Gaussian helpers."""

import math

import jax
import jax.numpy as jnp
import numpy as np

from repmatters.agents.config import Config
from repmatters.agents.networks import (MultiHeadDense, MultiTaskCritic, MultiTaskPolicy,
                                        PixelTorso, gaussian_kl_per_dim, gaussian_log_prob,
                                        gaussian_sample)

SMALL = Config(policy_torso_size=16, policy_head_size=8, critic_torso_size=16,
               critic_head_size=8, conv_channels=(4, 4, 4), init_std=0.3, min_std=1e-3)


def test_multi_head_dense_heads_are_independent_dense_layers():
  layer = MultiHeadDense(num_heads=3, features=4, shared_input=False)
  x = jax.random.normal(jax.random.PRNGKey(0), (5, 3, 6))  # [B, K, D]
  params = layer.init(jax.random.PRNGKey(1), x)
  y = layer.apply(params, x)
  kernel, bias = params["params"]["kernel"], params["params"]["bias"]
  assert kernel.shape == (3, 6, 4)
  for k in range(3):
    np.testing.assert_allclose(y[:, k], x[:, k] @ kernel[k] + bias[k], rtol=1e-5, atol=1e-5)
  shared = MultiHeadDense(num_heads=3, features=4, shared_input=True)
  xs = x[:, 0]
  ps = shared.init(jax.random.PRNGKey(1), xs)
  ys = shared.apply(ps, xs)
  assert ys.shape == (5, 3, 4)
  for k in range(3):
    np.testing.assert_allclose(ys[:, k], xs @ ps["params"]["kernel"][k] + ps["params"]["bias"][k],
                               rtol=1e-5, atol=1e-5)


def test_policy_outputs_bounded_means_and_initial_std():
  policy = MultiTaskPolicy(SMALL, num_tasks=3, action_size=5)
  obs = {"features": 3.0 * jax.random.normal(jax.random.PRNGKey(0), (7, 11))}
  params = policy.init(jax.random.PRNGKey(1), obs)
  mean, std = policy.apply(params, obs)
  assert mean.shape == (7, 3, 5) and std.shape == (7, 3, 5)
  assert np.all(np.abs(mean) <= 1.0)
  assert np.all(std >= SMALL.min_std)
  # Fresh heads have small outputs, so the std sits near init_std.
  assert 0.1 < float(jnp.median(std)) < 0.6
  # The torso is shared: its kernel sees the input once; heads are per task.
  assert params["params"]["MultiHeadDense_0"]["kernel"].shape == (3, 16, 8)


def test_critic_broadcasts_sample_axes_and_squashes_actions():
  critic = MultiTaskCritic(SMALL, num_tasks=2)
  obs = {"features": jax.random.normal(jax.random.PRNGKey(0), (4, 6))}
  actions = jax.random.normal(jax.random.PRNGKey(1), (4, 2, 3))
  params = critic.init(jax.random.PRNGKey(2), obs, actions)
  q = critic.apply(params, obs, actions)
  assert q.shape == (4, 2)
  samples = jax.random.normal(jax.random.PRNGKey(3), (5, 4, 2, 3))  # [N, B, K, A]
  q_samples = critic.apply(params, obs, samples)
  assert q_samples.shape == (5, 4, 2)
  for n in range(5):
    np.testing.assert_allclose(q_samples[n], critic.apply(params, obs, samples[n]), rtol=1e-5,
                               atol=1e-5)
  # tanh on the action input: huge actions saturate.
  big = critic.apply(params, obs, jnp.full((4, 2, 3), 50.0))
  bigger = critic.apply(params, obs, jnp.full((4, 2, 3), 500.0))
  np.testing.assert_allclose(big, bigger, rtol=1e-5, atol=1e-5)


def test_pixel_torso_and_pixel_policy():
  torso = PixelTorso(channels=(4, 4, 4), kernels=(4, 3, 3), stride=2)
  images = jax.random.randint(jax.random.PRNGKey(0), (2, 3, 32, 32, 3), 0, 255).astype(jnp.uint8)

  @jax.jit
  def run(key, images):
    params = torso.init(key, images)
    return torso.apply(params, images), torso.apply(params, images[:, ::-1])

  out, swapped = run(jax.random.PRNGKey(1), images)
  # 32 -> 15 -> 7 -> 3 (VALID, stride 2): 3 * 3 * 4 per camera, 3 cameras.
  assert out.shape == (2, 3 * 3 * 3 * 4)
  # Cameras share the conv weights: reversing the cameras reverses the feature blocks.
  np.testing.assert_allclose(swapped[:, :36], out[:, -36:], rtol=1e-5, atol=1e-5)
  # Paper size: 64 x 64 -> 31 -> 15 -> 7 with 64 channels.
  full = PixelTorso()
  big = jax.ShapeDtypeStruct((1, 1, 64, 64, 3), jnp.uint8)
  shape = jax.eval_shape(lambda k, x: full.apply(full.init(k, x), x), jax.random.PRNGKey(0), big)
  assert shape.shape == (1, 7 * 7 * 64)
  policy = MultiTaskPolicy(SMALL, num_tasks=2, action_size=5)
  obs = {"images": jax.ShapeDtypeStruct((2, 3, 32, 32, 3), jnp.uint8),
         "proprio": jax.ShapeDtypeStruct((2, 4), jnp.float32)}
  mean, std = jax.eval_shape(lambda k, o: policy.apply(policy.init(k, o), o),
                             jax.random.PRNGKey(2), obs)
  assert mean.shape == (2, 2, 5) and std.shape == (2, 2, 5)


def test_gaussian_helpers_match_closed_forms():
  mean, std = jnp.array([0.5, -1.0]), jnp.array([0.2, 2.0])
  x = jnp.array([0.1, 1.0])
  expected = sum(-0.5 * ((xi - m) / s)**2 - math.log(s) - 0.5 * math.log(2 * math.pi)
                 for xi, m, s in zip([0.1, 1.0], [0.5, -1.0], [0.2, 2.0]))
  np.testing.assert_allclose(gaussian_log_prob(mean, std, x), expected, rtol=1e-6)
  kl = gaussian_kl_per_dim(jnp.array(0.0), jnp.array(1.0), jnp.array(1.0), jnp.array(2.0))
  np.testing.assert_allclose(kl, math.log(2.0) + (1 + 1) / 8 - 0.5, rtol=1e-6)
  samples = gaussian_sample(jax.random.PRNGKey(0), mean, std, (20000,))
  np.testing.assert_allclose(jnp.mean(samples, 0), mean, atol=0.05)
  np.testing.assert_allclose(jnp.std(samples, 0), std, rtol=0.05)


def test_bfloat16_sampled_critic_shares_params_and_stays_close():
  obs = {"features": jax.random.normal(jax.random.PRNGKey(0), (4, 6))}
  actions = jax.random.uniform(jax.random.PRNGKey(1), (5, 4, 3, 2), minval=-1, maxval=1)
  full = MultiTaskCritic(SMALL, 3)
  low = MultiTaskCritic(SMALL, 3, dtype=jnp.bfloat16)
  params = full.init(jax.random.PRNGKey(2), obs, actions)
  # The same params pytree serves both (bfloat16 only inside the computation).
  assert (jax.tree.structure(low.init(jax.random.PRNGKey(2), obs, actions))
          == jax.tree.structure(params))
  q, q_low = full.apply(params, obs, actions), low.apply(params, obs, actions)
  assert q.dtype == q_low.dtype == jnp.float32 and q.shape == q_low.shape == (5, 4, 3)
  assert not np.array_equal(np.asarray(q), np.asarray(q_low))   # really computed in bfloat16
  np.testing.assert_allclose(q_low, q, atol=0.05 * float(jnp.max(jnp.abs(q))) + 1e-3)


def test_learner_update_with_bfloat16_sampled_q():
  from repmatters.agents import train as train_lib  # pylint: disable=import-outside-toplevel
  from repmatters.agents.point_mass import PointMass  # pylint: disable=import-outside-toplevel
  config = Config(policy_torso_size=16, policy_head_size=8, critic_torso_size=16,
                  critic_head_size=8, num_envs=4, unroll_length=4, updates_per_iteration=2,
                  iterations_per_chunk=4, batch_size=4, num_samples=3, replay_capacity=256,
                  min_replay_steps=16, scheduler="uniform", sampled_q_dtype="bfloat16")
  trainer = train_lib.make_train(config, PointMass(episode_length=8))
  state, metrics = trainer.chunk(trainer.init(jax.random.PRNGKey(0)))
  assert int(state.learner.num_updates) > 0
  assert all(np.all(np.isfinite(np.asarray(v))) for v in jax.tree.leaves(metrics))
  try:
    train_lib.make_train(config.replace(sampled_q_dtype="float16"), PointMass(episode_length=8))
  except ValueError as e:
    assert "sampled_q_dtype" in str(e)
  else:
    raise AssertionError("an unknown sampled_q_dtype was accepted")
