"""identifiable_factors: cube / TCP yaws modulo their symmetry from quaternions."""

import numpy as np
import pytest

from repmatters.data import states


def _quat(axis, angle):
  axis = np.asarray(axis, np.float64) / np.linalg.norm(axis)
  return np.r_[np.cos(angle / 2), np.sin(angle / 2) * axis]


def _mul(a, b):
  w1, x1, y1, z1 = a
  w2, x2, y2, z2 = b
  return np.array([w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2, w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                   w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2, w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2])


def _row(cube_quats, tcp_quat):
  f = dict(zip(states.FACTOR_NAMES, np.arange(len(states.FACTOR_NAMES), dtype=np.float64)))
  for c, q in zip(states.CUBES, cube_quats):
    f.update({f"{c}_q{a}": v for a, v in zip("wxyz", q)})
  f.update({f"tcp_q{a}": v for a, v in zip("wxyz", tcp_quat)})
  return np.array([f[n] for n in states.FACTOR_NAMES])


def test_yaws_modulo_symmetry_and_positions_kept():
  theta = 0.3
  yaw = _quat([0, 0, 1], theta)
  cubes = [yaw,                                              # plain yaw
           -_mul(yaw, _quat([0, 0, 1], np.pi / 2)),          # a quarter turn more, and q -> -q
           _mul(yaw, _quat([1, 0, 0], np.pi / 2))]           # tipped onto a side face
  tool_down = _mul(_quat([0, 0, 1], theta + np.pi), _quat([1, 0, 0], np.pi))
  rows = np.stack([_row(cubes, tool_down)])
  out, names = states.identifiable_factors(rows, states.FACTOR_NAMES)
  assert out.shape == (1, 17) and len(names) == 17
  col = dict(zip(names, out[0]))
  for c in states.CUBES:
    assert col[f"{c}_yaw_mod90"] == pytest.approx(theta, abs=1e-5)
  assert col["tcp_yaw_mod180"] == pytest.approx(theta, abs=1e-5)   # half-turn symmetric
  raw = dict(zip(states.FACTOR_NAMES, rows[0]))
  for n in ("green_x", "blue_z", "tcp_y", "gripper_opening"):
    assert col[n] == raw[n]
  assert not any("_q" in n for n in names)


def test_other_factor_sets_unchanged():
  f = np.random.RandomState(0).rand(5, 4)
  out, names = states.identifiable_factors(f, ("a_x", "a_y", "b_x", "b_y"))
  assert out is f and names == ("a_x", "a_y", "b_x", "b_y")
