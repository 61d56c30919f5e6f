"""The scripted lift expert solves lift on CPU (small batch, short horizon)."""

import jax
import jax.numpy as jnp
import numpy as np

from repmatters import sim
from repmatters.sim import expert


def test_lift_expert_succeeds():
  env = sim.make_env("lift", impl="jax")
  n = 2
  state = jax.jit(jax.vmap(env.reset))(jax.random.split(jax.random.PRNGKey(1), n))
  ex = jax.vmap(lambda _: expert.init(env))(jnp.arange(n))

  @jax.jit
  def step(s, e, k):
    a, e = jax.vmap(lambda s_, e_, k_: expert.act(env, s_, e_, k_, 0.0))(
        s, e, jax.random.split(k, n))
    return jax.vmap(env.step)(s, a), e

  ever = np.zeros(n)
  phases = set()
  for t in range(140):
    state, ex = step(state, ex, jax.random.PRNGKey(t))
    ever = np.maximum(ever, np.asarray(state.info["success"]))
    phases.update(np.asarray(ex["phase"]).tolist())
  assert ever.min() == 1.0, ever
  assert {expert.APPROACH, expert.DESCEND, expert.CLOSE, expert.CARRY} <= phases
  # Still holding the cube high at the end.
  np.testing.assert_array_equal(np.asarray(state.info["success"]), 1.0)
  assert np.all(np.asarray(state.rewards[:, env.task_names.index("grasp")]) == 1.0)
