"""The scripted lift expert solves lift on CPU (small batch, short horizon), and the cube it
holds does not creep out of the gripper."""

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
  held = []   # per step: cube height below the pinch point (m) while carried with a grasp
  privileged = jax.jit(jax.vmap(env.privileged))
  for t in range(200):
    state, ex = step(state, ex, jax.random.PRNGKey(t))
    ever = np.maximum(ever, np.asarray(state.info["success"]))
    phases.update(np.asarray(ex["phase"]).tolist())
    p = privileged(state)
    carried = (np.asarray(ex["phase"]) == expert.CARRY) & (np.asarray(p["grasp"]) > 0.5)
    held.append(np.where(carried, np.asarray(p["cube_pos"][:, 0, 2] - p["tcp"][:, 2]), np.nan))
  assert ever.min() == 1.0, ever
  assert {expert.APPROACH, expert.DESCEND, expert.CLOSE, expert.CARRY} <= phases
  # Still holding the cube high at the end.
  np.testing.assert_array_equal(np.asarray(state.info["success"]), 1.0)
  assert np.all(np.asarray(state.rewards[:, env.task_names.index("grasp")]) == 1.0)
  # Grasp slip: MuJoCo's soft friction lets a held cube creep down between the pads; with the
  # default impratio (1) it creeps 1.96 mm/s and falls out after about 20 s; the scene's
  # impratio (10) brings that to 0.30 mm/s (BUILD_NOTES.md "Grasp slip").
  held = np.array(held)  # [T, n]
  for e in range(n):
    steps = np.where(np.isfinite(held[:, e]))[0]
    assert len(steps) > 60, "env %d carried the cube only %d steps" % (e, len(steps))
    a, b = steps[20], steps[-1]   # after the grasp has settled
    slip_mm_per_s = (held[b, e] - held[a, e]) / ((b - a) * env.config.control_dt) * 1000
    assert slip_mm_per_s > -0.8, "env %d: the held cube slips %.2f mm/s" % (e, slip_mm_per_s)
