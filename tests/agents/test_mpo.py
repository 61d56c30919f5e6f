"""MPO loss pieces against hand-computed values, and dual updates that track the KL bounds."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import optax

from repmatters.agents import mpo
from repmatters.agents.config import Config


def test_e_step_weights_and_temperature_loss_by_hand():
  q = jnp.array([1.0, 2.0, 3.0]).reshape(3, 1, 1)  # [N=3, B=1, K=1]
  temperature = jnp.array([2.0])
  weights, loss = mpo.e_step_weights(q, temperature)
  e = np.exp(np.array([0.5, 1.0, 1.5]))
  np.testing.assert_allclose(weights[:, 0, 0], e / e.sum(), rtol=1e-6)
  # eta * (mean_B logsumexp(Q / eta) - log N), the epsilon term is added by mpo_loss.
  np.testing.assert_allclose(loss, 2.0 * (math.log(e.sum()) - math.log(3.0)), rtol=1e-6)
  # Weights carry no gradient; the loss's temperature gradient is eps-free dual gradient.
  grad = jax.grad(lambda t: mpo.e_step_weights(q, t)[1].sum())(temperature)
  t = 2.0
  lse = math.log(e.sum())
  softmax = e / e.sum()
  expected = lse - math.log(3.0) - float(np.sum(softmax * np.array([1.0, 2.0, 3.0]))) / t
  np.testing.assert_allclose(grad, [expected], rtol=1e-5)


def test_dual_parameterisation_and_clipping():
  config = Config(init_log_temperature=1.0, init_log_alpha_mean=-3.0, init_log_alpha_stddev=10.0)
  duals = mpo.init_duals(config, num_tasks=2, action_size=3)
  assert duals.log_temperature.shape == (2,)
  assert duals.log_alpha_mean.shape == (2, 3)
  np.testing.assert_allclose(mpo.dual_value(duals.log_temperature), math.log1p(math.e) + 1e-8,
                             rtol=1e-6)
  clipped = mpo.clip_duals(duals.replace(log_alpha_mean=jnp.full((2, 3), -50.0)))
  np.testing.assert_allclose(clipped.log_alpha_mean, -18.0)
  np.testing.assert_allclose(clipped.log_alpha_stddev, 10.0)


def _one_state_problem():
  """B=1, K=1, A=1: target N(0, 1), two samples a = -1 and a = +1 with Q = 0 and 1."""
  target_mean = jnp.zeros((1, 1, 1))
  target_std = jnp.ones((1, 1, 1))
  actions = jnp.array([-1.0, 1.0]).reshape(2, 1, 1, 1)
  q = jnp.array([0.0, 1.0]).reshape(2, 1, 1)
  return target_mean, target_std, actions, q


def test_mpo_loss_terms_by_hand():
  config = Config(epsilon=0.1, epsilon_mean=1e-3, epsilon_stddev=1e-5)
  target_mean, target_std, actions, q = _one_state_problem()
  duals = mpo.DualParams(log_temperature=jnp.array([0.0]), log_alpha_mean=jnp.zeros((1, 1)),
                         log_alpha_stddev=jnp.zeros((1, 1)))
  online_mean = jnp.full((1, 1, 1), 0.3)
  online_std = jnp.full((1, 1, 1), 0.8)
  loss, stats = mpo.mpo_loss(duals, online_mean, online_std, target_mean, target_std, actions, q,
                             config)
  eta = math.log(2.0) + 1e-8  # softplus(0)
  w = np.exp(np.array([0.0, 1.0]) / eta)
  w = w / w.sum()
  log_norm = lambda x, m, s: -0.5 * ((x - m) / s)**2 - math.log(s) - 0.5 * math.log(2 * math.pi)
  loss_mean = -(w[0] * log_norm(-1, 0.3, 1.0) + w[1] * log_norm(1, 0.3, 1.0))
  loss_std = -(w[0] * log_norm(-1, 0.0, 0.8) + w[1] * log_norm(1, 0.0, 0.8))
  kl_mean = 0.3**2 / 2  # KL(N(0,1) || N(0.3,1))
  kl_std = math.log(0.8) + 1 / (2 * 0.64) - 0.5  # KL(N(0,1) || N(0,0.8))
  lse = math.log(np.exp(np.array([0.0, 1.0]) / eta).sum())
  temperature_loss = eta * (0.1 + lse - math.log(2.0))
  alpha = math.log(2.0)
  expected = (loss_mean + loss_std + alpha * kl_mean + alpha * kl_std + temperature_loss +
              alpha * (1e-3 - kl_mean) + alpha * (1e-5 - kl_std))
  np.testing.assert_allclose(stats["policy_loss_mean"], [loss_mean], rtol=1e-5)
  np.testing.assert_allclose(stats["policy_loss_stddev"], [loss_std], rtol=1e-5)
  np.testing.assert_allclose(stats["kl_mean"], [kl_mean], rtol=1e-5)
  np.testing.assert_allclose(stats["kl_stddev"], [kl_std], rtol=1e-5)
  np.testing.assert_allclose(stats["temperature_loss"], [temperature_loss], rtol=1e-5)
  np.testing.assert_allclose(loss, expected, rtol=1e-5)


def test_dual_gradients_point_toward_the_bounds():
  config = Config(epsilon_mean=1e-3, epsilon_stddev=1e-5)
  target_mean, target_std, actions, q = _one_state_problem()
  duals = mpo.init_duals(config.replace(init_log_alpha_mean=0.0, init_log_alpha_stddev=0.0),
                         1, 1)

  def dual_grads(online_mean, online_std):
    fn = lambda d: mpo.mpo_loss(d, online_mean, online_std, target_mean, target_std, actions, q,
                                config)[0]
    return jax.grad(fn)(duals)

  # KL far above its bound: gradient descent raises alpha (negative gradient).
  g = dual_grads(jnp.full((1, 1, 1), 0.5), jnp.full((1, 1, 1), 0.5))
  assert float(g.log_alpha_mean[0, 0]) < 0 and float(g.log_alpha_stddev[0, 0]) < 0
  # Online equal to target: KL 0 < eps, so alpha is lowered.
  g = dual_grads(target_mean, target_std)
  assert float(g.log_alpha_mean[0, 0]) > 0 and float(g.log_alpha_stddev[0, 0]) > 0


def test_optimising_policy_and_duals_keeps_kl_near_its_bound():
  """A Q favouring large actions pulls the mean away; the duals hold KL_mean near eps_mean."""
  eps_mean, eps_std = 1e-2, 1e-4
  config = Config(epsilon=0.1, epsilon_mean=eps_mean, epsilon_stddev=eps_std,
                  init_log_temperature=1.0, init_log_alpha_mean=0.0, init_log_alpha_stddev=0.0)
  batch = 64
  target_mean = jnp.zeros((batch, 1, 1))
  target_std = jnp.full((batch, 1, 1), 0.5)
  actions = target_mean + target_std * jax.random.normal(jax.random.PRNGKey(0), (20, batch, 1, 1))
  q = 5.0 * actions[..., 0]  # [N, B, K]: the greedy direction is +inf.
  params = {"mean": jnp.zeros((batch, 1, 1)), "log_std": jnp.log(target_std)}
  duals = mpo.init_duals(config, 1, 1)
  policy_opt, dual_opt = optax.adam(1e-2), optax.adam(1e-2)
  policy_state, dual_state = policy_opt.init(params), dual_opt.init(duals)

  def loss_fn(p, d):
    return mpo.mpo_loss(d, p["mean"], jnp.exp(p["log_std"]), target_mean, target_std, actions, q,
                        config)

  @jax.jit
  def run(params, duals, policy_state, dual_state):
    def step(carry, _):
      params, duals, policy_state, dual_state = carry
      (_, stats), (gp, gd) = jax.value_and_grad(loss_fn, argnums=(0, 1), has_aux=True)(params,
                                                                                       duals)
      up, policy_state = policy_opt.update(gp, policy_state)
      ud, dual_state = dual_opt.update(gd, dual_state)
      params = optax.apply_updates(params, up)
      duals = mpo.clip_duals(optax.apply_updates(duals, ud))
      return (params, duals, policy_state, dual_state), stats
    return jax.lax.scan(step, (params, duals, policy_state, dual_state), None, length=3000)

  (params, duals, _, _), stats = run(params, duals, policy_state, dual_state)
  kl_mean = np.asarray(stats["kl_mean"][:, 0])
  kl_std = np.asarray(stats["kl_stddev"][:, 0])
  # The mean moved in the direction of higher Q, but only as far as the bound allows.
  assert float(jnp.mean(params["mean"])) > 0.02
  assert 0.5 * eps_mean < np.mean(kl_mean[-500:]) < 2.0 * eps_mean, kl_mean[-500:].mean()
  # The (slower) stddev dual pulls its KL down toward the much smaller bound.
  assert kl_std[-1] < 0.1 * kl_std.max(), (kl_std.max(), kl_std[-1])
  assert np.mean(kl_std[-500:]) < np.mean(kl_std[500:1000])
  # The alphas had to grow from softplus(0) to hold the constraints.
  assert float(mpo.dual_value(duals.log_alpha_mean)[0, 0]) > 1.5 * math.log(2.0)
  assert float(mpo.dual_value(duals.log_alpha_stddev)[0, 0]) > 1.5 * math.log(2.0)
  # The temperature dual holds the E-step weights' KL to uniform near epsilon.
  eta = mpo.dual_value(duals.log_temperature)[0]
  w = jax.nn.softmax(q[:, :, 0] / eta, axis=0)  # [N, B]
  kl_weights = float(jnp.mean(jnp.sum(w * jnp.log(w * q.shape[0]), axis=0)))
  assert 0.5 * config.epsilon < kl_weights < 1.5 * config.epsilon, kl_weights
