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
  trace = []   # per step: (phase, grasp, held cube height above the pinch point), each [n]
  privileged = jax.jit(jax.vmap(env.privileged))
  for t in range(200):
    state, ex = step(state, ex, jax.random.PRNGKey(t))
    ever = np.maximum(ever, np.asarray(state.info["success"]))
    phases.update(np.asarray(ex["phase"]).tolist())
    p = privileged(state)
    trace.append((np.asarray(ex["phase"]), np.asarray(p["grasp"]),
                  np.asarray(expert.held_cube_z(p))))
  assert ever.min() == 1.0, ever
  assert {expert.APPROACH, expert.DESCEND, expert.CLOSE, expert.CARRY} <= phases
  # Still holding the cube high at the end.
  np.testing.assert_array_equal(np.asarray(state.info["success"]), 1.0)
  assert np.all(np.asarray(state.rewards[:, env.task_names.index("grasp")]) == 1.0)
  # Grasp slip: MuJoCo's soft friction lets a held cube creep down between the pads; with the
  # default impratio (1) it creeps 1.96 mm/s and falls out after about 20 s; the scene's
  # impratio (10) brings that to 0.30 mm/s (BUILD_NOTES.md "Grasp slip").
  phase, grasp, held_z = (np.stack(x) for x in zip(*trace))  # [T, n] each
  creep = expert.creep_mm_per_s(phase, grasp, held_z, env.config.control_dt)
  for e in range(n):
    assert np.isfinite(creep[e]), "env %d carried the cube fewer than %d steps in a row" % (
        e, expert.CREEP_MIN_STEPS)
    assert creep[e] > -0.8, "env %d: the held cube slips %.2f mm/s" % (e, creep[e])
