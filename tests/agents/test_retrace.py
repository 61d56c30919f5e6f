"""Retrace targets against rlax (test-only dependency), including episode-end masking."""

import jax
import jax.numpy as jnp
import numpy as np
import rlax

from repmatters.agents.retrace import retrace_targets

L = 8
GAMMA = 0.99


def _sequence(seed, extra=()):
  keys = jax.random.split(jax.random.PRNGKey(seed), 4)
  shape = (L + 1,) + extra
  q = jax.random.normal(keys[0], shape)
  v = jax.random.normal(keys[1], shape)
  r = jax.random.uniform(keys[2], shape)
  log_rhos = 1.5 * jax.random.normal(keys[3], shape)
  return q, v, r, log_rhos


def _rlax_targets(q, v, r, log_rhos, lambda_, length):
  """rlax targets for transitions 0..length-1 of a window of length + 1 steps."""
  td = rlax.retrace_continuous(
      q_tm1=q[:length], q_t=q[1:length], v_t=v[1:length + 1], r_t=r[:length],
      discount_t=jnp.full((length,), GAMMA), log_rhos=log_rhos[1:length], lambda_=lambda_)
  return td + q[:length]


def test_matches_rlax_without_episode_end():
  for seed, lambda_ in ((0, 1.0), (1, 0.9), (2, 0.0)):
    q, v, r, log_rhos = _sequence(seed)
    targets, mask = retrace_targets(q, v, r, log_rhos, jnp.zeros((L + 1,)), GAMMA, lambda_)
    np.testing.assert_allclose(targets, _rlax_targets(q, v, r, log_rhos, lambda_, L), rtol=1e-5,
                               atol=1e-5)
    np.testing.assert_array_equal(mask, np.ones(L))


def test_lambda_zero_is_one_step_expected_sarsa():
  q, v, r, log_rhos = _sequence(3)
  targets, _ = retrace_targets(q, v, r, log_rhos, jnp.zeros((L + 1,)), GAMMA, 0.0)
  np.testing.assert_allclose(targets, r[:L] + GAMMA * v[1:], rtol=1e-6)


def test_episode_end_truncates_the_window_and_masks_the_rest():
  q, v, r, log_rhos = _sequence(4)
  for end in (0, 1, 3, L - 1, L):
    done = jnp.zeros((L + 1,)).at[end].set(1.0)
    targets, mask = retrace_targets(q, v, r, log_rhos, done, GAMMA, 1.0)
    # Transitions 0..end-1 are valid; transition `end` has no next observation.
    np.testing.assert_array_equal(mask, (np.arange(L) < end).astype(np.float32))
    if end > 0:
      length = min(end, L)
      expected = _rlax_targets(q, v, r, log_rhos, 1.0, length)
      np.testing.assert_allclose(targets[:length], expected, rtol=1e-5, atol=1e-5)


def test_trailing_batch_and_task_axes_are_independent_sequences():
  q, v, r, log_rhos = _sequence(5, extra=(3, 2))  # [L+1, B, K]
  done = jnp.zeros((L + 1, 3, 1)).at[2, 1, 0].set(1.0)
  targets, mask = retrace_targets(q, v, r, log_rhos, done, GAMMA, 0.95)
  assert targets.shape == (L, 3, 2) and mask.shape == (L, 3, 2)
  for b in range(3):
    for k in range(2):
      length = 2 if b == 1 else L
      expected = _rlax_targets(q[:, b, k], v[:, b, k], r[:, b, k], log_rhos[:, b, k], 0.95, length)
      np.testing.assert_allclose(targets[:length, b, k], expected, rtol=1e-5, atol=1e-5)
      assert float(mask[:, b, k].sum()) == length
