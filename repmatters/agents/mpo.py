"""MPO policy loss with decoupled mean / stddev KL constraints, one set of duals per task head.

E-step: N actions sampled from the target policy, non-parametric weights softmax(Q / eta) and the
temperature dual loss eta * (eps + mean logsumexp(Q / eta) - log N). M-step: weighted maximum
likelihood of the samples under two partially-online Gaussians (online mean with target std,
target mean with online std), each kept near the target by a per-dimension KL constraint with
its own Lagrange multiplier. Duals live in log space: value = softplus(x) + 1e-8, with x clipped
below at -18 after every step, and have their own optimiser (see learner.py).

Shapes: N samples, B states, K tasks, A action dimensions.
"""

from typing import Dict, Tuple

import jax
import jax.numpy as jnp
from flax import struct

from repmatters.agents.config import Config
from repmatters.agents.networks import gaussian_kl_per_dim, gaussian_log_prob

MIN_LOG_DUAL = -18.0


@struct.dataclass
class DualParams:
  """Lagrange multipliers in log space, one temperature per task, one alpha per task and dim."""
  log_temperature: jax.Array  # [K]
  log_alpha_mean: jax.Array  # [K, A]
  log_alpha_stddev: jax.Array  # [K, A]


def init_duals(config: Config, num_tasks: int, action_size: int) -> DualParams:
  return DualParams(
      log_temperature=jnp.full((num_tasks,), config.init_log_temperature, jnp.float32),
      log_alpha_mean=jnp.full((num_tasks, action_size), config.init_log_alpha_mean, jnp.float32),
      log_alpha_stddev=jnp.full((num_tasks, action_size), config.init_log_alpha_stddev,
                                jnp.float32))


def dual_value(log_value: jax.Array) -> jax.Array:
  return jax.nn.softplus(log_value) + 1e-8


def clip_duals(duals: DualParams) -> DualParams:
  return jax.tree.map(lambda x: jnp.maximum(x, MIN_LOG_DUAL), duals)


def e_step_weights(q_values: jax.Array, temperature: jax.Array) -> Tuple[jax.Array, jax.Array]:
  """Non-parametric E-step.

  Args:
    q_values: [N, B, K] Q of the sampled actions.
    temperature: [K] (positive).
  Returns:
    weights [N, B, K] (softmax over N, no gradient) and the temperature loss [K].
  """
  num_samples = q_values.shape[0]
  tempered = jax.lax.stop_gradient(q_values) / temperature  # [N, B, K]
  weights = jax.lax.stop_gradient(jax.nn.softmax(tempered, axis=0))
  logsumexp = jax.scipy.special.logsumexp(tempered, axis=0)  # [B, K]
  # temperature * (eps + mean_B logsumexp - log N) without the eps term, which the caller adds.
  loss = temperature * (jnp.mean(logsumexp, axis=0) - jnp.log(num_samples))  # [K]
  return weights, loss


def weighted_log_likelihood(weights: jax.Array, mean: jax.Array, std: jax.Array,
                            actions: jax.Array) -> jax.Array:
  """-mean_B sum_N w log pi(a) per task.

  weights [N, B, K], mean / std [B, K, A], actions [N, B, K, A] -> [K].
  """
  log_prob = gaussian_log_prob(mean, std, actions)  # [N, B, K]
  return -jnp.mean(jnp.sum(weights * log_prob, axis=0), axis=0)


def mpo_loss(duals: DualParams, online_mean: jax.Array, online_std: jax.Array,
             target_mean: jax.Array, target_std: jax.Array, sampled_actions: jax.Array,
             sampled_q: jax.Array, config: Config) -> Tuple[jax.Array, Dict[str, jax.Array]]:
  """Decoupled MPO loss summed over task heads; differentiable in the online policy and duals.

  Args:
    duals: DualParams with [K] / [K, A] leaves.
    online_mean, online_std: [B, K, A] online policy.
    target_mean, target_std: [B, K, A] target policy (the samples' distribution).
    sampled_actions: [N, B, K, A] samples from the target policy.
    sampled_q: [N, B, K] target critic on them.
  Returns:
    (scalar loss, stats of [K] arrays).
  """
  target_mean = jax.lax.stop_gradient(target_mean)
  target_std = jax.lax.stop_gradient(target_std)
  sampled_actions = jax.lax.stop_gradient(sampled_actions)

  temperature = dual_value(duals.log_temperature)  # [K]
  alpha_mean = dual_value(duals.log_alpha_mean)  # [K, A]
  alpha_stddev = dual_value(duals.log_alpha_stddev)  # [K, A]

  weights, temperature_loss = e_step_weights(sampled_q, temperature)
  temperature_loss = temperature_loss + temperature * config.epsilon  # [K]

  # M-step: each half of the policy is fitted with the other half held at the target.
  loss_mean = weighted_log_likelihood(weights, online_mean, target_std, sampled_actions)  # [K]
  loss_stddev = weighted_log_likelihood(weights, target_mean, online_std, sampled_actions)

  kl_mean = jnp.mean(gaussian_kl_per_dim(target_mean, target_std, online_mean, target_std),
                     axis=0)  # [K, A]
  kl_stddev = jnp.mean(gaussian_kl_per_dim(target_mean, target_std, target_mean, online_std),
                       axis=0)  # [K, A]

  penalty_mean = jnp.sum(jax.lax.stop_gradient(alpha_mean) * kl_mean, axis=-1)  # [K]
  penalty_stddev = jnp.sum(jax.lax.stop_gradient(alpha_stddev) * kl_stddev, axis=-1)
  alpha_loss_mean = jnp.sum(alpha_mean * (config.epsilon_mean - jax.lax.stop_gradient(kl_mean)),
                            axis=-1)  # [K]
  alpha_loss_stddev = jnp.sum(
      alpha_stddev * (config.epsilon_stddev - jax.lax.stop_gradient(kl_stddev)), axis=-1)

  per_task = (loss_mean + loss_stddev + penalty_mean + penalty_stddev + temperature_loss +
              alpha_loss_mean + alpha_loss_stddev)  # [K]
  # Effective sample size of the E-step weights, as a fraction of N.
  ess = 1.0 / jnp.sum(jnp.square(weights), axis=0) / weights.shape[0]  # [B, K]
  stats = {
      "policy_loss_mean": loss_mean,
      "policy_loss_stddev": loss_stddev,
      "temperature": temperature,
      "temperature_loss": temperature_loss,
      "kl_mean": jnp.mean(kl_mean, axis=-1),
      "kl_stddev": jnp.mean(kl_stddev, axis=-1),
      "alpha_mean": jnp.mean(alpha_mean, axis=-1),
      "alpha_stddev": jnp.mean(alpha_stddev, axis=-1),
      "ess_fraction": jnp.mean(ess, axis=0),
      "policy_std": jnp.mean(online_std, axis=(0, 2)),
  }
  return jnp.sum(per_task), stats
