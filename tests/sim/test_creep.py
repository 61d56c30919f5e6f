"""The creep of a held cube (rollout.py's report): the rate over the longest carried stretch."""

import numpy as np

from repmatters.sim import expert


def test_creep_over_the_longest_carried_stretch():
  steps, dt = 200, 0.05
  phase = np.full((steps, 3), expert.APPROACH)
  grasp = np.zeros((steps, 3))
  held_z = np.zeros((steps, 3))
  # env 0: carried from step 50 to the end, sinking 1 mm per step (20 mm/s).
  phase[50:, 0], grasp[50:, 0] = expert.CARRY, 1.0
  held_z[:, 0] = -0.001 * np.maximum(np.arange(steps) - 50, 0)
  # env 1: a short carry (10 steps) then a long one (steps 100-199) holding still, after a drop
  # of 5 mm during the settle steps.
  phase[20:30, 1], grasp[20:30, 1] = expert.CARRY, 1.0
  held_z[20:30, 1] = -0.05 * np.arange(10)          # fast, but too short to count
  phase[100:, 1], grasp[100:, 1] = expert.CARRY, 1.0
  held_z[100:, 1] = np.where(np.arange(100) < 10, -0.0005 * np.arange(100), -0.005)
  # env 2: carries without a grasp: no figure.
  phase[:, 2] = expert.CARRY
  creep = expert.creep_mm_per_s(phase, grasp, held_z, dt)
  np.testing.assert_allclose(creep[0], -20.0, rtol=1e-5)
  np.testing.assert_allclose(creep[1], 0.0, atol=1e-6)
  assert np.isnan(creep[2])
