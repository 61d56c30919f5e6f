"""Env API: shapes under vmap, determinism, bad inputs, MJX against MuJoCo C, resets."""

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest
from mujoco import mjx

from repmatters import sim
from repmatters.sim import env as env_lib, scene

N = 2


@pytest.fixture(scope="module")
def env():
  return sim.make_env("lift", impl="jax")


@pytest.fixture(scope="module")
def fns(env):
  return jax.jit(jax.vmap(env.reset)), jax.jit(jax.vmap(env.step))


@pytest.fixture(scope="module")
def states(env, fns):
  reset, step = fns
  s0 = reset(jax.random.split(jax.random.PRNGKey(0), N))
  s1 = step(s0, jnp.zeros((N, 5)))
  return s0, s1


def test_bad_task_name():
  with pytest.raises(ValueError, match="lift, push, stack"):
    sim.make_env("pick")
  with pytest.raises(ValueError, match="impl"):
    sim.make_env("lift", impl="cuda")
  with pytest.raises(ValueError, match="unknown cameras"):
    sim.make_env("lift", cameras=("top",))
  with pytest.raises(ValueError, match="unknown env config key"):
    sim.make_env("lift", impl="jax", episode_lenght=10)


def test_api_attributes(env):
  assert env.task_names == ("reach_green", "grasp", "lift_green")
  assert env.main_task == "lift_green" and env.action_size == 5
  assert isinstance(env.mj_model, mujoco.MjModel)
  assert env.impl == "jax" and env.n_substeps == 10
  assert set(sim.make_env("stack", impl="jax").task_names) >= {"place_wide", "stack"}
  push = sim.make_env("push", impl="jax")
  assert push.main_task == "match_positions" and push.match_targets.shape == (2, 3)


def test_shapes_under_vmap(states, env):
  s0, s1 = states
  for s in (s0, s1):
    assert s.obs["proprio"].shape == (N, env_lib.PROPRIO_SIZE * env_lib.PROPRIO_HISTORY)
    assert s.obs["features"].shape == (N, env_lib.FEATURES_SIZE)
    assert s.rewards.shape == (N, 3) and s.rewards.dtype == jnp.float32
    assert s.reward.shape == (N,) and s.done.shape == (N,)
    assert s.info["success"].shape == (N,)
    assert all(np.all(np.isfinite(v)) for v in jax.tree.leaves(s.obs))
  np.testing.assert_array_equal(s1.info["step"], [1, 1])
  np.testing.assert_array_equal(s1.reward, s1.rewards[:, env.main_task_index])


def test_reset_is_random_settled_and_inside_basket(env, states):
  s0, _ = states
  cubes = np.asarray(s0.data.xpos[:, env.ids.cube_body])            # [N, 3, 3]
  assert not np.allclose(cubes[0], cubes[1])
  np.testing.assert_allclose(cubes[..., 2], scene.CUBE_REST_Z, atol=2e-3)
  assert np.all(np.abs(cubes[..., :2] - scene.BASKET_CENTER[:2]) < scene.BASKET_HALF - 0.025)
  tcp = np.asarray(s0.data.site_xpos[:, env.ids.pinch_site])
  assert np.all(tcp >= np.array(env.config.init_tcp_lo) - 2e-3)
  assert np.all(tcp <= np.array(env.config.init_tcp_hi) + 2e-3)
  assert np.all(np.abs(np.asarray(s0.data.qvel)) < 0.5)


def test_determinism(env, fns):
  reset, step = fns
  keys = jax.random.split(jax.random.PRNGKey(7), N)
  a = step(reset(keys), jnp.full((N, 5), 0.3))
  b = step(reset(keys), jnp.full((N, 5), 0.3))
  for x, y in zip(jax.tree.leaves(a), jax.tree.leaves(b)):
    np.testing.assert_array_equal(np.asarray(x), np.asarray(y))


def test_bad_actions_are_zeroed_counted_and_clipped(env, fns, states):
  _, step = fns
  s0, _ = states
  bad = jnp.array([[jnp.nan, 0.0, jnp.inf, 0.0, 0.0], [5.0, -7.0, 0.0, 0.0, 0.0]])
  s = step(s0, bad)
  np.testing.assert_array_equal(s.metrics["bad_actions"], [2.0, 0.0])
  assert all(np.all(np.isfinite(v)) for v in jax.tree.leaves(s.obs))
  clipped = step(s0, jnp.array([[0.0] * 5, [1.0, -1.0, 0.0, 0.0, 0.0]]))
  np.testing.assert_allclose(s.data.qpos[1], clipped.data.qpos[1], atol=1e-6)


def test_velocity_command_moves_tcp(env, fns, states):
  _, step = fns
  s, _ = states
  tcp0 = np.asarray(s.data.site_xpos[:, env.ids.pinch_site])
  for _ in range(5):
    s = step(s, jnp.tile(jnp.array([[0.0, 0.0, -1.0, 0.0, 0.0]]), (N, 1)))
  dz = np.asarray(s.data.site_xpos[:, env.ids.pinch_site])[:, 2] - tcp0[:, 2]
  # 5 steps of 50 ms at 0.07 m/s, less the servo's start-up lag.
  assert np.all(dz < -0.012) and np.all(dz > -0.0176), dz


def test_mjx_matches_mujoco_c(env, states):
  """Same model, state and controls: MJX (JAX) and mj_step agree over 40 physics steps."""
  s0, _ = states
  m = env.mj_model
  d = mujoco.MjData(m)
  d.qpos[:] = np.asarray(s0.data.qpos[0])
  d.qvel[:] = np.asarray(s0.data.qvel[0])
  ctrl = np.asarray(s0.data.ctrl[0]).copy()
  ctrl[:7] += 0.05                                  # move every arm joint
  ctrl[7:] = 0.02                                   # close the fingers part way
  d.ctrl[:] = ctrl
  dx = mjx.put_data(m, d)
  mx = env.mjx_model
  stepper = jax.jit(lambda dd: jax.lax.fori_loop(0, 40, lambda _, x: mjx.step(mx, x), dd))
  dx = stepper(dx)
  for _ in range(40):
    mujoco.mj_step(m, d)
  np.testing.assert_allclose(np.asarray(dx.qpos), d.qpos, atol=1e-3)   # float32 vs float64
  np.testing.assert_allclose(np.asarray(dx.qvel), d.qvel, atol=2e-2)


def test_batch_env_auto_resets_to_fresh_states(env):
  benv = sim.BatchEnv(env, N)
  s = jax.jit(benv.reset)(jax.random.PRNGKey(3))
  step = jax.jit(benv.step)
  # Env 1 is on the last step of its episode; env 0 is not.
  last = env.config.episode_length - 1
  s = s.replace(info={**s.info, "step": jnp.array([0, last], jnp.int32)})
  cubes0 = np.asarray(s.data.xpos[:, env.ids.cube_body])
  s = step(s, jnp.zeros((N, 5)))
  np.testing.assert_array_equal(s.done, [0.0, 1.0])
  np.testing.assert_array_equal(s.info["step"], [1, 0])      # env 1 starts a fresh episode
  cubes1 = np.asarray(s.data.xpos[:, env.ids.cube_body])
  np.testing.assert_allclose(cubes1[0], cubes0[0], atol=2e-3)   # env 0 carries on
  assert not np.allclose(cubes1[1], cubes0[1], atol=1e-2)       # env 1: new random cubes
  assert s.info["final_obs"]["features"].shape == (N, env_lib.FEATURES_SIZE)
  # The final observation is the episode's last one, not the fresh state's.
  assert not np.allclose(s.info["final_obs"]["features"][1], s.obs["features"][1])
