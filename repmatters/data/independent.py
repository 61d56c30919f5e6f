"""Scenes whose ground-truth factors vary independently, composed from stored states.

MIG and DCI assume factors drawn independently of one another (as in the disentanglement
benchmarks' datasets, which enumerate every combination). Frames of trajectories do not have
this: a held-out split of 15 episodes shows each resting cube at about 15 places, so every cube
coordinate, and every latent that tells the episodes apart, carries nearly the same information,
and no latent can stand out for one factor. Here a scene takes the robot (arm and fingers: the
TCP pose and gripper opening) of one stored step and each cube's pose from another step, all
drawn independently from the same split, so each factor keeps its marginal distribution over the
dataset while the factors decorrelate. Two rules keep a scene plausible:
- a cube lifted in its step is held there, so a draw of a lifted cube takes that cube's pose in
  the robot's step instead (the held cube stays in the fingers; a resting one stays put);
- cubes that would overlap each other, or the fingers, are drawn again.
"""

import functools
from typing import Tuple

import numpy as np

from repmatters.data import states
from repmatters.sim import scene

CUBE_CLEARANCE = 2.0 * scene.CUBE_HALF * 1.1   # cube centres closer than this (xy) overlap...
FINGER_CLEARANCE = 0.045                       # ...and a cube this close to the TCP, the fingers.


def _overlaps(cube_pos: np.ndarray, tcp_pos: np.ndarray, from_robot: np.ndarray) -> np.ndarray:
  """bool[N]: some pair of cubes f[N, 3, 3] overlaps, or a cube not of the robot's step sits in
  the fingers (tcp f[N, 3])."""
  bad = np.zeros(len(cube_pos), bool)
  n = cube_pos.shape[1]
  for i in range(n):
    for j in range(i + 1, n):
      d = cube_pos[:, i] - cube_pos[:, j]
      bad |= (np.linalg.norm(d[:, :2], axis=-1) < CUBE_CLEARANCE) & (
          np.abs(d[:, 2]) < 2.0 * scene.CUBE_HALF)
    near = np.linalg.norm(cube_pos[:, i] - tcp_pos, axis=-1) < FINGER_CLEARANCE
    bad |= near & ~from_robot[:, i]
  return bad


def compose(dataset, steps: np.ndarray, num: int, rng: np.random.Generator,
            max_rounds: int = 100) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
  """`num` composed scenes from global step indices `steps` of `dataset` (a `reader.Dataset`).

  Returns qpos f32[num, nq], factors f32[num, 29] (FACTOR_NAMES order) and the source steps
  int64[num, 1 + 3] (the robot's, then each cube's).
  """
  steps = np.asarray(steps, np.int64)
  if steps.size == 0:
    raise ValueError("no steps to compose scenes from")
  ids = _ids()
  cube_cols = [np.arange(a, a + 7) for a in ids.cube_qpos]
  out = np.zeros((0, 1 + len(cube_cols)), np.int64)
  for _ in range(max_rounds):
    k = 2 * (num - len(out)) + 16
    robot = rng.choice(steps, k)
    cubes = rng.choice(steps, (k, len(cube_cols)))
    held = states.lifted(_own_cube_pos(dataset, cubes))                 # [k, 3]
    cubes = np.where(held, robot[:, None], cubes)
    pos = _own_cube_pos(dataset, cubes)                                # [k, 3, 3]
    bad = _overlaps(pos, dataset.steps["tcp_pos"][robot], cubes == robot[:, None])
    good = np.concatenate([robot[:, None], cubes], axis=1)[~bad]
    out = np.concatenate([out, good])[:num]
    if len(out) == num:
      break
  else:
    raise RuntimeError("could not compose %d scenes without overlaps from %d steps"
                       % (num, steps.size))
  robot, cubes = out[:, 0], out[:, 1:]
  qpos = np.array(dataset.steps["qpos"][robot], np.float32)
  for c, cols in enumerate(cube_cols):
    qpos[:, cols] = dataset.steps["qpos"][cubes[:, c]][:, cols]
  fields = {"tcp_pos": dataset.steps["tcp_pos"][robot],
            "tcp_quat": dataset.steps["tcp_quat"][robot],
            "gripper": dataset.steps["gripper"][robot],
            "cube_pos": _own_cube_pos(dataset, cubes),
            "cube_quat": _own(dataset, "cube_quat", cubes)}
  return qpos, states.factor_vector_np(fields), out


def _own(dataset, field: str, cubes: np.ndarray) -> np.ndarray:
  """Each cube's own entry of a per-cube field f[T, 3, ...] at its step: cubes int[K, 3]."""
  vals = dataset.steps[field][cubes]                                   # [K, 3, 3, ...]
  c = np.arange(cubes.shape[1])
  return vals[:, c, c]


def _own_cube_pos(dataset, cubes: np.ndarray) -> np.ndarray:
  return _own(dataset, "cube_pos", cubes)


@functools.lru_cache(maxsize=1)
def _ids() -> scene.SceneIds:
  """Ids of the basket cell (one scene for every domain)."""
  return scene.SceneIds(scene.build_mj_model())
