"""Ground truth and a small scene for testing the renderers.

`mj_ray_image` casts each pixel ray of a camera with MuJoCo C's `mj_ray`.
`TEST_XML` has every geom type the renderer supports, a bounded and an infinite
plane, a material, directional/spot/point lights, three cameras (one on a moving
body), a free body, a hinged arm, a hidden (group 3) geom and invisible (alpha 0) geoms. Geoms do
not collide (it is for rendering only; MJX has no ellipsoid-box collision).
"""

from typing import Sequence, Tuple

import mujoco
import numpy as np

from repmatters.render import camera
from repmatters.render import raycast

TEST_XML = """
<mujoco model="render_test">
  <default><geom contype="0" conaffinity="0"/></default>
  <visual><headlight active="1" ambient="0.1 0.1 0.1" diffuse="0.3 0.3 0.3"/></visual>
  <asset>
    <material name="floor" rgba="0.55 0.6 0.65 1"/>
    <material name="red" rgba="0.9 0.15 0.1 1" emission="0.1"/>
    <material name="ghost" rgba="1 1 1 0"/>
  </asset>
  <worldbody>
    <light name="sun" directional="true" pos="0 0 3" dir="0.3 0.2 -1" diffuse="0.5 0.5 0.5"
           ambient="0.05 0.05 0.05" castshadow="true"/>
    <light name="spot" pos="0.6 -0.6 1.5" dir="-0.4 0.4 -1" cutoff="40" exponent="2"
           diffuse="0.4 0.4 0.3" castshadow="true"/>
    <light name="bulb" type="point" pos="-0.5 0.5 0.8" diffuse="0.2 0.2 0.25"
           attenuation="1 0.1 0"/>
    <camera name="front" pos="1.3 -1.1 0.9" xyaxes="0.65 0.76 0 -0.35 0.3 0.89" fovy="45"/>
    <camera name="top" pos="0.05 0 1.9" xyaxes="1 0 0 0 1 0" fovy="50"/>
    <geom name="floor" type="plane" size="0 0 0.05" material="floor"/>
    <geom name="wall" type="plane" size="0.4 0.3 0.01" pos="-0.6 0 0.3"
          zaxis="1 0 0" rgba="0.8 0.8 0.3 1"/>
    <geom name="block" type="box" size="0.1 0.15 0.05" pos="0.3 0.3 0.05"
          euler="0 0 20" rgba="0.2 0.7 0.3 1"/>
    <geom name="ball" type="sphere" size="0.08" pos="-0.2 -0.3 0.08" rgba="0.9 0.9 0.2 1"/>
    <geom name="egg" type="ellipsoid" size="0.12 0.06 0.05" pos="0.35 -0.25 0.1"
          euler="30 10 40" rgba="0.3 0.3 0.9 1"/>
    <geom name="rod" type="capsule" fromto="-0.4 0.3 0.05 -0.1 0.45 0.2" size="0.04"
          material="red"/>
    <geom name="hidden" type="sphere" size="0.2" pos="0 0 0.5" group="3" rgba="1 0 1 1"/>
    <geom name="clear" type="box" size="0.2 0.2 0.2" pos="0.1 0 0.6" rgba="1 1 1 0"/>
    <geom name="ghost" type="sphere" size="0.15" pos="-0.2 0.1 0.7" material="ghost"/>
    <body name="cube" pos="0 0 0.3">
      <freejoint/>
      <geom name="cube" type="box" size="0.05 0.05 0.05" rgba="0.9 0.5 0.1 1"/>
      <geom name="cube_nub" type="capsule" size="0.02 0.03" pos="0 0 0.08" rgba="0.1 0.9 0.9 1"/>
    </body>
    <body name="arm" pos="0 0 0.1">
      <joint name="yaw" type="hinge" axis="0 0 1" range="-3 3"/>
      <geom name="post" type="capsule" fromto="0 0 0 0 0 0.35" size="0.03" rgba="0.6 0.6 0.6 1"/>
      <body name="forearm" pos="0 0 0.35">
        <joint name="pitch" type="hinge" axis="0 1 0" range="-1.5 1.5"/>
        <geom name="link" type="capsule" fromto="0 0 0 0.3 0 0" size="0.025" material="red"/>
        <geom name="pad" type="box" size="0.01 0.03 0.04" pos="0.32 0 0" rgba="0.2 0.2 0.2 1"/>
        <geom name="knob" type="ellipsoid" size="0.03 0.04 0.02" pos="0.15 0 0.03"
              rgba="0.9 0.2 0.8 1"/>
        <camera name="wrist" pos="0.1 0 0.12" xyaxes="0 -1 0 0.8 0 0.6" fovy="70"/>
      </body>
    </body>
  </worldbody>
</mujoco>
"""


def test_model() -> mujoco.MjModel:
  return mujoco.MjModel.from_xml_string(TEST_XML)


def random_state(mj_model: mujoco.MjModel, mj_data: mujoco.MjData,
                 rng: np.random.Generator) -> None:
  """Random pose of the free body and hinges of TEST_XML, then mj_forward (in place)."""
  mujoco.mj_resetData(mj_model, mj_data)
  qpos = mj_data.qpos
  for j in range(mj_model.njnt):
    adr = mj_model.jnt_qposadr[j]
    if mj_model.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE:
      qpos[adr:adr + 3] = rng.uniform([-0.4, -0.4, 0.05], [0.4, 0.4, 0.5])
      q = rng.normal(size=4)
      qpos[adr + 3:adr + 7] = q / np.linalg.norm(q)
    elif mj_model.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE:
      lo, hi = mj_model.jnt_range[j] if mj_model.jnt_limited[j] else (-np.pi, np.pi)
      qpos[adr] = rng.uniform(lo, hi)
  mujoco.mj_forward(mj_model, mj_data)


def mj_ray_image(mj_model: mujoco.MjModel, mj_data: mujoco.MjData, cam_id: int,
                 height: int, width: int,
                 geomgroup: Sequence[int] = raycast.DEFAULT_GEOMGROUP
                 ) -> Tuple[np.ndarray, np.ndarray]:
  """Per-pixel (geom id int32[H, W], distance f64[H, W]) from mujoco.mj_ray (-1 on a miss)."""
  origin, dirs = camera.world_rays(mj_model, mj_data, cam_id, height, width)
  group = np.asarray(geomgroup, dtype=np.uint8)
  ids = np.empty(len(dirs), np.int32)
  dist = np.empty(len(dirs), np.float64)
  gid = np.zeros(1, np.int32)
  for i, vec in enumerate(dirs):
    dist[i] = mujoco.mj_ray(mj_model, mj_data, origin, vec, group, 1, -1, gid)
    ids[i] = gid[0]
  return ids.reshape(height, width), dist.reshape(height, width)


def random_basket_state(mj_model: mujoco.MjModel, mj_data: mujoco.MjData,
                        rng: np.random.Generator, spread: float = 0.6) -> None:
  """A random state of the basket cell (repmatters.sim.scene), then mj_forward (in place).

  Arm joints: the home posture plus uniform noise of +-`spread` rad, clipped to the
  joint ranges (spread=None: uniform over the whole ranges); fingers anywhere in their
  stroke; cubes at random x 0.5-0.7, y -0.1..0.1 resting or up to 10 cm above the
  basket floor, random orientation.
  """
  from repmatters.sim import scene  # pylint: disable=g-import-not-at-top
  ids = scene.SceneIds(mj_model)
  mujoco.mj_resetData(mj_model, mj_data)
  qpos = mj_data.qpos
  lo, hi = ids.arm_range[:, 0], ids.arm_range[:, 1]
  if spread is None:
    q = rng.uniform(lo, hi)
  else:
    q = np.clip(scene.HOME_QPOS + rng.uniform(-spread, spread, 7), lo, hi)
  qpos[ids.arm_qpos] = q
  qpos[ids.finger_qpos] = rng.uniform(0, scene.FINGER_STROKE, 2)
  for adr in ids.cube_qpos:
    qpos[adr:adr + 3] = [rng.uniform(0.5, 0.7), rng.uniform(-0.1, 0.1),
                         scene.CUBE_REST_Z + rng.uniform(0.0, 0.1)]
    quat = rng.normal(size=4)
    qpos[adr + 3:adr + 7] = quat / np.linalg.norm(quat)
  mujoco.mj_forward(mj_model, mj_data)


def batch_data(mj_model: mujoco.MjModel, datas: Sequence[mujoco.MjData], impl: str = "jax"):
  """Stacks MjData states into one batched mjx.Data (leading axis = len(datas)).

  impl="warp": a Warp Data from vmap(make_data) with the states' qpos and the pose
  fields a renderer reads (geoms, cameras, bodies, lights) copied from MjData, so no
  MJX-Warp physics kernel has to be compiled. From mujoco-mjx 4.1 on that includes
  `_impl.geom_xquat`, the orientations MuJoCo Warp's BVH and renderer read (make_data
  leaves them at qpos0).
  """
  import jax  # pylint: disable=g-import-not-at-top
  import jax.numpy as jnp  # pylint: disable=g-import-not-at-top
  from mujoco import mjx  # pylint: disable=g-import-not-at-top
  if impl != "warp":
    parts = [mjx.put_data(mj_model, d) for d in datas]
    return jax.tree.map(lambda *x: jnp.stack(x), *parts)
  n = len(datas)
  batch = jax.vmap(lambda _: mjx.make_data(mj_model, impl="warp", naconmax=64 * n, njmax=64))(
      jnp.arange(n))
  get = lambda name, shape=None: jnp.asarray(
      np.stack([getattr(d, name).reshape(shape or getattr(d, name).shape) for d in datas]),
      jnp.float32)
  batch = batch.replace(
      qpos=get("qpos"), xpos=get("xpos"), xmat=get("xmat", (-1, 3, 3)),
      xquat=get("xquat"), subtree_com=get("subtree_com"), geom_xpos=get("geom_xpos"),
      geom_xmat=get("geom_xmat", (-1, 3, 3)), cam_xpos=get("cam_xpos"),
      cam_xmat=get("cam_xmat", (-1, 3, 3)))
  impl = {"_impl.light_xpos": get("light_xpos"), "_impl.light_xdir": get("light_xdir")}
  if hasattr(batch._impl, "geom_xquat"):  # pylint: disable=protected-access
    # mujoco-mjx >= 4.1: Warp's BVH and renderer read geom_xquat, not geom_xmat
    impl["_impl.geom_xquat"] = get("geom_xquat")
  return batch.tree_replace(impl)
