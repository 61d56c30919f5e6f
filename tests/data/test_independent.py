"""data.independent: scenes composed from stored steps, with independently drawn factors."""

import types

import numpy as np
import pytest

from repmatters.data import independent
from repmatters.data import states
from repmatters.sim import scene

IDS = scene.SceneIds(scene.build_mj_model())
NQ = 30


def _dataset(num_steps=400, seed=0, correlated=True, lifted_every=0):
  """A stand-in for reader.Dataset: steps whose cubes and TCP all move together (correlated)."""
  rng = np.random.default_rng(seed)
  t = np.linspace(0.0, 1.0, num_steps)
  cube_pos = np.zeros((num_steps, 3, 3), np.float32)
  for c in range(3):   # the cubes far apart in y, all sliding along x with t
    cube_pos[:, c, 0] = -0.1 + 0.2 * (t if correlated else rng.random(num_steps))
    cube_pos[:, c, 1] = -0.12 + 0.12 * c
    cube_pos[:, c, 2] = scene.CUBE_REST_Z
  tcp = np.stack([-0.1 + 0.2 * t, np.full_like(t, 0.2), np.full_like(t, 0.3)], -1)
  if lifted_every:
    lift = np.arange(num_steps) % lifted_every == 0
    cube_pos[lift, 0, 2] += 0.1                    # green held: in the fingers
    tcp[lift] = cube_pos[lift, 0]
  qpos = rng.normal(size=(num_steps, NQ)).astype(np.float32)
  quat = rng.normal(size=(num_steps, 3, 4)).astype(np.float32)
  for c, a in enumerate(IDS.cube_qpos):
    qpos[:, a:a + 3] = cube_pos[:, c]
    qpos[:, a + 3:a + 7] = quat[:, c]
  steps = {"qpos": qpos, "cube_pos": cube_pos, "cube_quat": quat,
           "tcp_pos": tcp.astype(np.float32), "tcp_quat": rng.normal(size=(num_steps, 4)),
           "gripper": rng.random(num_steps).astype(np.float32)}
  return types.SimpleNamespace(steps=steps)


def test_each_part_comes_from_its_own_step():
  ds = _dataset()
  qpos, factors, src = independent.compose(ds, np.arange(400), 64, np.random.default_rng(1))
  assert qpos.shape == (64, NQ) and factors.shape == (64, 29) and src.shape == (64, 4)
  robot, cubes = src[:, 0], src[:, 1:]
  cube_cols = np.concatenate([np.arange(a, a + 7) for a in IDS.cube_qpos])
  other = np.setdiff1d(np.arange(NQ), cube_cols)
  np.testing.assert_array_equal(qpos[:, other], ds.steps["qpos"][robot][:, other])
  for c, a in enumerate(IDS.cube_qpos):
    np.testing.assert_array_equal(qpos[:, a:a + 7], ds.steps["qpos"][cubes[:, c], a:a + 7])
  expect = states.factor_vector_np({
      "cube_pos": np.stack([ds.steps["cube_pos"][cubes[:, c], c] for c in range(3)], 1),
      "cube_quat": np.stack([ds.steps["cube_quat"][cubes[:, c], c] for c in range(3)], 1),
      "tcp_pos": ds.steps["tcp_pos"][robot], "tcp_quat": ds.steps["tcp_quat"][robot],
      "gripper": ds.steps["gripper"][robot]})
  np.testing.assert_array_equal(factors, expect)


def test_factors_decorrelate():
  ds = _dataset(num_steps=2000)
  names = list(states.FACTOR_NAMES)
  cols = [names.index(n) for n in ("green_x", "yellow_x", "blue_x", "tcp_x")]
  stored = states.factor_vector_np({k: ds.steps[k] for k in
                                    ("cube_pos", "cube_quat", "tcp_pos", "tcp_quat", "gripper")})
  assert np.corrcoef(stored[:, cols].T).min() > 0.99          # trajectories: all one factor
  _, factors, _ = independent.compose(ds, np.arange(2000), 2000, np.random.default_rng(2))
  r = np.corrcoef(factors[:, cols].T)
  assert np.abs(r - np.eye(4)).max() < 0.1                    # composed: independent


def test_lifted_cube_stays_with_the_robot_and_nothing_overlaps():
  ds = _dataset(num_steps=400, correlated=False, lifted_every=4)
  _, factors, src = independent.compose(ds, np.arange(400), 512, np.random.default_rng(3))
  green_lifted = ds.steps["cube_pos"][src[:, 1], 0, 2] > scene.CUBE_REST_Z + 0.05
  assert green_lifted.any()
  np.testing.assert_array_equal(src[green_lifted, 1], src[green_lifted, 0])
  pos = factors[:, :9].reshape(-1, 3, 3)
  tcp = factors[:, 21:24]
  for i in range(3):
    for j in range(i + 1, 3):
      d = pos[:, i] - pos[:, j]
      apart = (np.linalg.norm(d[:, :2], axis=-1) >= independent.CUBE_CLEARANCE) | (
          np.abs(d[:, 2]) >= 2 * scene.CUBE_HALF)
      assert apart.all()
    own = src[:, 1 + i] == src[:, 0]
    far = np.linalg.norm(pos[:, i] - tcp, axis=-1) >= independent.FINGER_CLEARANCE
    assert (far | own).all()


def test_impossible_compositions_fail_clearly():
  ds = _dataset(num_steps=50)
  ds.steps["cube_pos"][:, :, :] = ds.steps["cube_pos"][:, :1, :]     # all cubes in one place
  with pytest.raises(RuntimeError, match="without overlaps"):
    independent.compose(ds, np.arange(50), 8, np.random.default_rng(0), max_rounds=3)
  with pytest.raises(ValueError, match="no steps"):
    independent.compose(ds, np.arange(0), 8, np.random.default_rng(0))
