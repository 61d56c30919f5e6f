"""The multi-task MPO learner: state, losses and one jittable update step.

A batch holds B sequences of L + 1 steps (batch-major): obs leaves [B, L+1, ...], action
[B, L+1, A], log_prob [B, L+1] (behaviour), rewards [B, L+1, K], done [B, L+1]. Every task head
learns from every sequence (hindsight assignment of all task rewards).
"""

from typing import Any, Dict, NamedTuple, Tuple

import jax
import jax.numpy as jnp
import optax
from flax import struct

from repmatters.agents import mpo
from repmatters.agents import normalizer as normalizer_lib
from repmatters.agents.config import Config
from repmatters.agents.networks import gaussian_log_prob, gaussian_sample, make_networks
from repmatters.agents.retrace import retrace_targets


@struct.dataclass
class LearnerState:
  policy_params: Any
  critic_params: Any
  target_policy_params: Any
  target_critic_params: Any
  duals: mpo.DualParams
  policy_opt_state: Any
  critic_opt_state: Any
  dual_opt_state: Any
  normalizer: normalizer_lib.NormalizerState
  num_updates: jax.Array  # int32[]


class Learner(NamedTuple):
  """Pure functions of the learner, closed over the config and networks."""
  init: Any  # (key, example_obs) -> LearnerState
  update: Any  # (LearnerState, batch, key) -> (LearnerState, stats)
  policy_apply: Any  # (policy_params, normalizer, obs) -> (mean, std) [..., K, A]
  critic_apply: Any  # (critic_params, normalizer, obs, actions) -> q [..., K]


def _optimizer(learning_rate: float, max_grad_norm: float) -> optax.GradientTransformation:
  return optax.chain(optax.clip_by_global_norm(max_grad_norm), optax.adam(learning_rate))


def critic_loss(critic_params: Any, critic_apply: Any, obs: Any, actions: jax.Array,
                targets: jax.Array, mask: jax.Array) -> Tuple[jax.Array, Dict[str, jax.Array]]:
  """Masked squared TD error of every head.

  obs leaves [B, L, ...]; actions [B, L, K, A]; targets [B, L, K]; mask [B, L, K].
  """
  q = critic_apply(critic_params, obs, actions)  # [B, L, K]
  error = jnp.where(mask > 0, q - targets, 0.0)
  denom = jnp.maximum(jnp.sum(mask), 1.0)
  loss = 0.5 * jnp.sum(jnp.square(error)) / denom
  per_task_count = jnp.maximum(jnp.sum(mask, axis=(0, 1)), 1.0)
  stats = {
      "critic_loss": 0.5 * jnp.sum(jnp.square(error), axis=(0, 1)) / per_task_count,  # [K]
      "q_mean": jnp.sum(jnp.where(mask > 0, q, 0.0), axis=(0, 1)) / per_task_count,
      "target_mean": jnp.sum(jnp.where(mask > 0, targets, 0.0), axis=(0, 1)) / per_task_count,
  }
  return loss, stats


def make_learner(config: Config, num_tasks: int, action_size: int) -> Learner:
  """Builds the learner for K = num_tasks heads and A = action_size."""
  policy_net, critic_net, sampled_critic_net = make_networks(config, num_tasks, action_size)
  policy_opt = _optimizer(config.learning_rate, config.max_grad_norm)
  critic_opt = _optimizer(config.learning_rate, config.max_grad_norm)
  dual_opt = optax.adam(config.dual_learning_rate)
  num_samples = config.num_samples

  def policy_apply(params, normalizer, obs):
    obs = normalizer_lib.normalize(normalizer, obs, config.normalize_observations)
    return policy_net.apply(params, obs)

  def critic_apply(params, normalizer, obs, actions):
    obs = normalizer_lib.normalize(normalizer, obs, config.normalize_observations)
    return critic_net.apply(params, obs, actions)

  def sampled_critic_apply(params, normalizer, obs, actions):
    """critic_apply in Config.sampled_q_dtype (the same params), for the sampled actions."""
    obs = normalizer_lib.normalize(normalizer, obs, config.normalize_observations)
    return sampled_critic_net.apply(params, obs, actions)

  def init(key: jax.Array, example_obs: Dict[str, jax.Array]) -> LearnerState:
    """example_obs: one observation without batch axis."""
    policy_key, critic_key = jax.random.split(key)
    obs = jax.tree.map(lambda x: jnp.asarray(x)[None], example_obs)
    actions = jnp.zeros((1, num_tasks, action_size), jnp.float32)
    policy_params = policy_net.init(policy_key, obs)
    critic_params = critic_net.init(critic_key, obs, actions)
    duals = mpo.init_duals(config, num_tasks, action_size)
    return LearnerState(
        policy_params=policy_params,
        critic_params=critic_params,
        target_policy_params=policy_params,
        target_critic_params=critic_params,
        duals=duals,
        policy_opt_state=policy_opt.init(policy_params),
        critic_opt_state=critic_opt.init(critic_params),
        dual_opt_state=dual_opt.init(duals),
        normalizer=normalizer_lib.init(example_obs),
        num_updates=jnp.int32(0))

  def update(state: LearnerState, batch: Dict[str, Any],
             key: jax.Array) -> Tuple[LearnerState, Dict[str, jax.Array]]:
    obs = batch["obs"]  # leaves [B, L+1, ...]
    batch_size, length = batch["action"].shape[:2]
    norm = state.normalizer
    actions = jnp.broadcast_to(batch["action"][:, :, None, :],
                               (batch_size, length, num_tasks, action_size))  # [B, L+1, K, A]

    # Targets from the target networks (no gradient).
    target_mean, target_std = policy_apply(state.target_policy_params, norm, obs)  # [B, L+1, K, A]
    sampled = gaussian_sample(key, target_mean, target_std, (num_samples,))  # [N, B, L+1, K, A]
    sampled_q = sampled_critic_apply(state.target_critic_params, norm, obs,
                                     sampled)  # [N, B, L+1, K]
    value = jnp.mean(sampled_q, axis=0)  # [B, L+1, K]
    stored_q = critic_apply(state.target_critic_params, norm, obs, actions)  # [B, L+1, K]
    log_rhos = gaussian_log_prob(target_mean, target_std, actions) - batch["log_prob"][..., None]
    to_time_major = lambda x: jnp.swapaxes(x, 0, 1)
    targets, mask = retrace_targets(
        to_time_major(stored_q), to_time_major(value), to_time_major(batch["rewards"]),
        to_time_major(log_rhos), to_time_major(batch["done"])[..., None], config.discount,
        config.retrace_lambda)
    targets, mask = to_time_major(targets), to_time_major(mask)  # [B, L, K]

    # Critic step.
    obs_head = jax.tree.map(lambda x: x[:, :-1], obs)
    critic_fn = lambda p: critic_loss(p, lambda p_, o, a: critic_apply(p_, norm, o, a), obs_head,
                                      actions[:, :-1], targets, mask)
    (c_loss, c_stats), c_grads = jax.value_and_grad(critic_fn, has_aux=True)(state.critic_params)
    c_updates, critic_opt_state = critic_opt.update(c_grads, state.critic_opt_state,
                                                    state.critic_params)
    critic_params = optax.apply_updates(state.critic_params, c_updates)

    # Policy and dual step on all L + 1 states of the sequences.
    flat = lambda x: x.reshape((batch_size * length,) + x.shape[2:])
    flat_samples = lambda x: x.reshape((num_samples, batch_size * length) + x.shape[3:])

    def policy_fn(policy_params, duals):
      online_mean, online_std = policy_apply(policy_params, norm, obs)
      return mpo.mpo_loss(duals, flat(online_mean), flat(online_std), flat(target_mean),
                          flat(target_std), flat_samples(sampled), flat_samples(sampled_q), config)

    (p_loss, p_stats), (p_grads, d_grads) = jax.value_and_grad(
        policy_fn, argnums=(0, 1), has_aux=True)(state.policy_params, state.duals)
    p_updates, policy_opt_state = policy_opt.update(p_grads, state.policy_opt_state,
                                                    state.policy_params)
    policy_params = optax.apply_updates(state.policy_params, p_updates)
    d_updates, dual_opt_state = dual_opt.update(d_grads, state.dual_opt_state, state.duals)
    duals = mpo.clip_duals(optax.apply_updates(state.duals, d_updates))

    # Hard target refresh every target_update_period updates.
    num_updates = state.num_updates + 1
    target_policy_params = optax.periodic_update(policy_params, state.target_policy_params,
                                                 num_updates, config.target_update_period)
    target_critic_params = optax.periodic_update(critic_params, state.target_critic_params,
                                                 num_updates, config.target_update_period)

    new_state = LearnerState(
        policy_params=policy_params, critic_params=critic_params,
        target_policy_params=target_policy_params, target_critic_params=target_critic_params,
        duals=duals, policy_opt_state=policy_opt_state, critic_opt_state=critic_opt_state,
        dual_opt_state=dual_opt_state, normalizer=norm, num_updates=num_updates)
    stats = dict(c_stats)
    stats.update(p_stats)
    stats["critic_loss_total"] = c_loss
    stats["policy_loss_total"] = p_loss
    stats["valid_fraction"] = jnp.mean(mask)
    stats["critic_grad_norm"] = optax.tree.norm(c_grads)
    stats["policy_grad_norm"] = optax.tree.norm(p_grads)
    return new_state, stats

  return Learner(init=init, update=update, policy_apply=policy_apply, critic_apply=critic_apply)
