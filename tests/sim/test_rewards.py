"""The paper's reward functions against hand-computed values."""

import numpy as np

import jax.numpy as jnp

from repmatters.sim import rewards, scene

Z = scene.CUBE_REST_Z


def facts(tcp=(0.6, 0, 0.2), green=(0.6, 0, Z), yellow=(0.65, 0, Z), grasp=0.0):
  return rewards.Facts(tcp=jnp.array(tcp), green=jnp.array(green), yellow=jnp.array(yellow),
                       grasp=jnp.array(grasp))


def test_stol_closed_form():
  assert float(rewards.stol(0.01, 0.02, 0.15)) == 1.0
  assert float(rewards.stol(-0.019, 0.02, 0.15)) == 1.0
  # At |v| = r the reward is exactly 0.05 (tanh^2(atanh(sqrt .95)) = 0.95).
  np.testing.assert_allclose(float(rewards.stol(0.15, 0.02, 0.15)), 0.05, atol=1e-6)
  v = 0.07
  expected = 1 - np.tanh(np.arctanh(np.sqrt(0.95)) / 0.15 * v) ** 2
  np.testing.assert_allclose(float(rewards.stol(v, 0.02, 0.15)), expected, rtol=1e-6)
  np.testing.assert_allclose(float(rewards.stol(0.0, 0.0, 0.01)), 1.0, atol=1e-7)  # 1 - tanh(0)^2


def test_slin_and_btol():
  assert float(rewards.slin(0.01, 0.03, 0.10)) == 0.0
  assert float(rewards.slin(0.2, 0.03, 0.10)) == 1.0
  np.testing.assert_allclose(float(rewards.slin(0.065, 0.03, 0.10)), 0.5, rtol=1e-6)
  assert float(rewards.btol(0.029, 0.03)) == 1.0
  assert float(rewards.btol(-0.031, 0.03)) == 0.0


def test_reach_and_lift():
  f = facts(tcp=(0.6, 0.0, Z + 0.015))
  assert float(rewards.reach_green(f)) == 1.0           # within 2 cm
  f = facts(tcp=(0.6, 0.0, Z + 0.15))
  np.testing.assert_allclose(float(rewards.reach_green(f)), 0.05, atol=1e-5)
  assert float(rewards.lift_green(facts())) == 0.0
  np.testing.assert_allclose(float(rewards.lift_green(facts(green=(0.6, 0, Z + 0.065)))), 0.5,
                             rtol=1e-5)
  assert float(rewards.lift_green(facts(green=(0.6, 0, Z + 0.2)))) == 1.0


def test_place_and_stack():
  on_top = facts(green=(0.65, 0.0, Z + 0.05), yellow=(0.65, 0.0, Z))
  assert float(rewards.place_wide(on_top)) == 1.0
  # place_narrow has eps 0: only the tanh branch, which is 1 at zero distance.
  np.testing.assert_allclose(float(rewards.place_narrow(on_top)), 1.0, atol=1e-6)
  np.testing.assert_allclose(
      float(rewards.place_narrow(facts(green=(0.65, 0.0, Z + 0.06), yellow=(0.65, 0.0, Z)))),
      0.05, atol=1e-5)
  assert float(rewards.stack(on_top)) == 1.0
  held = on_top._replace(grasp=jnp.array(1.0))
  assert float(rewards.stack(held)) == 0.0                   # grasp must be released
  side = facts(green=(0.69, 0.0, Z + 0.05), yellow=(0.65, 0.0, Z))
  assert float(rewards.stack(side)) == 0.0                   # 4 cm off in x > 3 cm
  # Green resting on the floor beside yellow: d_z = 0 -> |0 + 0.05| > 1 cm -> 0.
  assert float(rewards.stack(facts(green=(0.65, 0.0, Z), yellow=(0.65, 0.0, Z)))) == 0.0


def test_match_positions():
  t1, t2 = rewards.MATCH_TARGETS
  assert float(rewards.match_positions(facts(green=t1, yellow=t2))) == 2.0
  assert float(rewards.match_positions(facts(green=t1 + np.array([0.015, 0, 0]), yellow=t1))) == 1.0
  assert float(rewards.match_positions(facts(green=t1 + np.array([0.025, 0, 0]), yellow=t1))) == 0.0


def test_domains():
  assert rewards.DOMAINS["lift"] == (("reach_green", "grasp", "lift_green"), "lift_green")
  assert rewards.DOMAINS["stack"][1] == "stack" and len(rewards.DOMAINS["stack"][0]) == 6
  assert rewards.DOMAINS["push"] == (("reach_green", "reach_yellow", "match_positions"),
                                     "match_positions")
  for names, main in rewards.DOMAINS.values():
    assert main in names and all(n in rewards.REWARDS for n in names)
