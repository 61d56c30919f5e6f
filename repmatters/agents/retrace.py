"""Retrace targets over stored sequences (Munos et al. 2016), masked at episode ends.

A sequence holds L + 1 consecutive steps of one env, t = 0..L. Step t stores the observation
x_t, the action a_t, the behaviour log-prob log mu(a_t|x_t), every task's reward r_t of that
transition and done_t (1 when the transition ended the episode, whose next observation is then
not stored). Episode ends are time limits (truncation): targets bootstrap, they never stop.

  G_{L-1} = r_{L-1} + gamma V(x_L)
  G_t     = r_t + gamma (V(x_{t+1}) - c_{t+1} Q(x_{t+1}, a_{t+1}) + c_{t+1} G_{t+1})
  c_t     = lambda min(1, pi(a_t|x_t) / mu(a_t|x_t)) * valid_t

where valid_t = prod_{s <= t} (1 - done_s) says transition t lies in the sequence's first
episode. Setting c_{t+1} = 0 where transition t + 1 is the last of its episode makes G_t
bootstrap from V(x_{t+1}), and transitions that are not valid get no loss.
"""

from typing import Tuple

import jax
import jax.numpy as jnp


def retrace_targets(q: jax.Array, v: jax.Array, rewards: jax.Array, log_rhos: jax.Array,
                    done: jax.Array, discount: float,
                    lambda_: float) -> Tuple[jax.Array, jax.Array]:
  """Time-major Retrace targets.

  Args:
    q: [L+1, ...] target Q of the stored actions.
    v: [L+1, ...] target value estimate E_pi Q(x_t, .).
    rewards: [L+1, ...] reward of transition t (the last one is unused).
    log_rhos: [L+1, ...] log pi(a_t|x_t) - log mu(a_t|x_t).
    done: [L+1, ...] (broadcastable to q) 1 where transition t ended its episode.
    discount: gamma.
    lambda_: Retrace lambda.
  Returns:
    targets [L, ...] for t = 0..L-1 and their loss mask valid [L, ...] (0 or 1).
  """
  done = jnp.broadcast_to(done, q.shape)
  valid = jnp.cumprod(1.0 - done, axis=0)  # [L+1, ...]
  c = lambda_ * jnp.exp(jnp.minimum(log_rhos, 0.0)) * valid  # [L+1, ...]
  last = rewards[-2] + discount * v[-1]  # G_{L-1}

  def body(g_next, xs):
    reward, v_next, q_next, c_next = xs
    g = reward + discount * (v_next - c_next * q_next + c_next * g_next)
    return g, g

  # Scan t = L-2 .. 0 with (r_t, v_{t+1}, q_{t+1}, c_{t+1}).
  xs = (rewards[:-2], v[1:-1], q[1:-1], c[1:-1])
  _, earlier = jax.lax.scan(body, last, xs, reverse=True)
  targets = jnp.concatenate([earlier, last[None]], axis=0)  # [L, ...]
  return jax.lax.stop_gradient(targets), valid[:-1]
