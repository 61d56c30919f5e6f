"""Cube layouts: their rules, sampled layouts, and push resets that start unsolved."""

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
RULES = dict(min_distance=_C.cube_min_distance, own_clearance=_C.push_own_clearance)
UNSOLVED = dict(RULES, attempts=32, candidates=256)       # SawyerBasketEnv's choice for push


def test_fallback_layout_is_valid():
  xy = jnp.asarray(layout.FALLBACK_XY) + CENTER
  assert bool(layout.layout_valid(xy, TARGETS, **RULES))
  assert bool(layout.layout_valid(xy, TARGETS, **dict(RULES, own_clearance=0.0)))
  assert np.all(np.abs(layout.FALLBACK_XY) <= _C.cube_spread)


def test_validity_rules_each_reject():
  """Each layout breaks one rule only: valid with that rule relaxed, invalid under it."""
  cases = {   # offsets from the basket centre (green, yellow, blue); the rule each breaks
      "own_clearance": [[-0.045, 0.045], [0.045, 0.045], [-0.045, -0.045]],      # green on t1
      # green and yellow 7.07 cm apart (the spacing rule), else valid:
      "min_distance": [[-0.045, 0.005], [0.005, -0.045], [0.045, 0.045]],
  }
  for rule, offsets in cases.items():
    xy = jnp.asarray(offsets) + CENTER
    relaxed = dict(RULES, **{rule: 0.0})
    assert bool(layout.layout_valid(xy, TARGETS, **relaxed)), rule
    assert not bool(layout.layout_valid(xy, TARGETS, **RULES)), rule
  # Blue 5.95 cm from t1, every centre >= 7.5 cm from the others: the foreign-target rule alone.
  xy = jnp.asarray([[0.01, 0.055], [0.055, -0.01], [-0.058, -0.058]]) + CENTER
  assert bool(layout.layout_valid(xy, TARGETS, **RULES))
  blocked = xy.at[2].set(CENTER + jnp.array([-0.058, -0.009]))
  assert not bool(layout.layout_valid(blocked, TARGETS, **RULES))
  assert bool(layout.layout_valid(blocked, TARGETS, **dict(RULES, min_distance=0.059)))


def test_shared_layout_ignores_own_targets():
  """With own_clearance 0 (lift, stack, default push) a cube may start on its own target."""
  keys = jax.random.split(jax.random.PRNGKey(1), 1024)
  xy = jax.jit(jax.vmap(lambda k: layout.sample_cube_layout(
      k, center=CENTER, targets=TARGETS, spread=_C.cube_spread,
      min_distance=_C.cube_min_distance)))(keys)                          # [N, 3, 2]
  assert bool(jnp.all(layout.layout_valid(xy, TARGETS, **dict(RULES, own_clearance=0.0))))
  own = np.linalg.norm(np.asarray(xy[:, :2]) - np.asarray(TARGETS)[None], axis=-1)
  assert np.mean(own < 0.02) > 0.1


def test_sampled_layouts_are_valid_and_spread():
  keys = jax.random.split(jax.random.PRNGKey(0), 1024)
  xy = jax.jit(jax.vmap(lambda k: layout.sample_cube_layout(
      k, center=CENTER, targets=TARGETS, spread=_C.cube_spread, **UNSOLVED)))(keys)  # [N, 3, 2]
  assert bool(jnp.all(layout.layout_valid(xy, TARGETS, **RULES)))
  fallback = np.all(np.isclose(np.asarray(xy), np.asarray(layout.FALLBACK_XY + CENTER)), (-2, -1))
  assert fallback.mean() < 2e-3
  rel = np.asarray(xy - CENTER)
  assert np.all(np.abs(rel) <= _C.cube_spread + 1e-6)
  # A quadrant holding a target lies wholly within 7.5 cm of it: green never enters yellow's
  # (+x, -y), yellow never green's (-x, +y), blue neither; every other quadrant is used.
  expected = ({(0, 0), (0, 1), (1, 1)}, {(0, 0), (1, 0), (1, 1)}, {(0, 0), (1, 1)})
  for cube in range(3):
    assert set(map(tuple, (rel[:, cube] > 0).astype(int))) == expected[cube], cube


def test_push_layout_setting():
  assert _C.push_layout == "unsolved"
  with pytest.raises(ValueError, match="push_layout"):
    sim.make_env("push", impl="jax", push_layout="random")


@pytest.mark.parametrize("push_layout", ["unsolved", "balanced"])
def test_push_resets_start_unsolved_and_settled(push_layout):
  env = sim.make_env("push", impl="jax", push_layout=push_layout)
  reset = jax.jit(jax.vmap(env.reset))
  mi = env.task_names.index("match_positions")
  st = reset(jax.random.split(jax.random.PRNGKey(0), 16))
  assert np.all(np.asarray(st.rewards[:, mi]) == 0.0)
  cubes = np.asarray(st.data.xpos[:, env.ids.cube_body])               # [16, 3, 3]
  np.testing.assert_allclose(cubes[..., 2], scene.CUBE_REST_Z, atol=2e-3)
  own = np.linalg.norm(cubes[:, :2, :2] - rewards.MATCH_TARGETS[None, :, :2], axis=-1)
  assert np.all(own > 0.03)


def _own_target_distances(sampler, n=2048):
  xy = jax.jit(jax.vmap(lambda k: sampler(
      k, center=CENTER, targets=TARGETS, spread=_C.cube_spread, **UNSOLVED)))(
          jax.random.split(jax.random.PRNGKey(3), n))                          # [N, 3, 2]
  assert bool(jnp.all(layout.layout_valid(xy, TARGETS, **RULES)))
  return np.linalg.norm(np.asarray(xy[:, :2]) - np.asarray(TARGETS), axis=-1)  # [N, 2]


def test_the_cube_placed_last_starts_nearer_its_target_unless_balanced():
  """Sequential placement squeezes the last cube (yellow) toward its own target (session 41:
  median 3.9 cm against green's 4.8); the balanced sampler gives both one distribution."""
  d = _own_target_distances(layout.sample_cube_layout)
  assert np.median(d[:, 0]) - np.median(d[:, 1]) > 0.006
  assert np.quantile(d[:, 0], 0.9) - np.quantile(d[:, 1], 0.9) > 0.02
  d = _own_target_distances(layout.sample_balanced_layout)
  # (the rules are symmetric under the point reflection through the basket centre that swaps
  # the two targets; what is left is sampling noise: 1 and 6 mm on this seed)
  assert abs(np.median(d[:, 0]) - np.median(d[:, 1])) < 0.003
  assert abs(np.quantile(d[:, 0], 0.9) - np.quantile(d[:, 1], 0.9)) < 0.01
  assert np.all(d > _C.push_own_clearance - 1e-6)

