"""Push layout: its rules, sampled layouts, and push resets that start unsolved."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from repmatters import sim
from repmatters.sim import env as env_lib
from repmatters.sim import layout, rewards, scene

TARGETS = jnp.asarray(rewards.MATCH_TARGETS[:, :2])
CENTER = jnp.asarray(scene.BASKET_CENTER[:2])
_C = env_lib.default_config()
RULES = dict(min_distance=_C.cube_min_distance, own_clearance=_C.push_own_clearance,
             foreign_clearance=_C.push_foreign_clearance)


def test_fallback_layout_is_valid():
  xy = jnp.asarray(layout.FALLBACK_XY) + CENTER
  assert bool(layout.push_layout_valid(xy, TARGETS, **RULES))
  assert np.all(np.abs(layout.FALLBACK_XY) <= _C.cube_spread)


def test_validity_rules_each_reject():
  """Each layout breaks one rule only: valid with that rule relaxed, invalid under it."""
  cases = {   # offsets from the basket centre (green, yellow, blue); the rule each breaks
      "own_clearance": [[-0.045, 0.045], [0.045, 0.045], [-0.045, -0.045]],      # green on t1
      "foreign_clearance": [[0.045, 0.045], [-0.045, 0.045], [-0.045, -0.045]],  # yellow on t1
      "min_distance": [[-0.037, -0.028], [-0.008, 0.057], [0.03, -0.007]],  # blue 7 cm from green
  }
  for rule, offsets in cases.items():
    xy = jnp.asarray(offsets) + CENTER
    relaxed = dict(RULES, **{rule: 0.0})
    assert bool(layout.push_layout_valid(xy, TARGETS, **relaxed)), rule
    assert not bool(layout.push_layout_valid(xy, TARGETS, **RULES)), rule


def test_sampled_layouts_are_valid_and_spread():
  keys = jax.random.split(jax.random.PRNGKey(0), 1024)
  xy = jax.jit(jax.vmap(lambda k: layout.sample_push_layout(
      k, center=CENTER, targets=TARGETS, spread=_C.cube_spread, **RULES)))(keys)   # [N, 3, 2]
  assert bool(jnp.all(layout.push_layout_valid(xy, TARGETS, **RULES)))
  fallback = np.all(np.isclose(np.asarray(xy), np.asarray(layout.FALLBACK_XY + CENTER)), (-2, -1))
  assert fallback.mean() < 2e-3
  rel = np.asarray(xy - CENTER)
  assert np.all(np.abs(rel) <= _C.cube_spread + 1e-6)
  for cube in range(3):                                                 # every quadrant used
    assert len(set(map(tuple, (rel[:, cube] > 0).astype(int)))) == 4, cube


def test_push_layout_setting():
  assert _C.push_layout == "shared"
  with pytest.raises(ValueError, match="push_layout"):
    sim.make_env("push", impl="jax", push_layout="random")


def test_push_resets_start_unsolved_and_settled():
  env = sim.make_env("push", impl="jax", push_layout="unsolved")
  reset = jax.jit(jax.vmap(env.reset))
  mi = env.task_names.index("match_positions")
  st = reset(jax.random.split(jax.random.PRNGKey(0), 16))
  assert np.all(np.asarray(st.rewards[:, mi]) == 0.0)
  cubes = np.asarray(st.data.xpos[:, env.ids.cube_body])               # [16, 3, 3]
  np.testing.assert_allclose(cubes[..., 2], scene.CUBE_REST_Z, atol=2e-3)
  own = np.linalg.norm(cubes[:, :2, :2] - rewards.MATCH_TARGETS[None, :, :2], axis=-1)
  assert np.all(own > 0.03)
