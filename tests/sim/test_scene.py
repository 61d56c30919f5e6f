"""The basket-cell model: named parts, kinematics against MuJoCo C, cameras, collision filter."""

import itertools

import jax
import jax.numpy as jnp
import mujoco
import numpy as np

from repmatters.sim import kinematics, scene


def _model():
  return scene.build_mj_model()


def test_named_parts_exist():
  m = _model()
  for body in ("green", "yellow", "blue", "hand", "l0", "l6"):
    assert mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, body) >= 0, body
  for cam in ("front_left", "front_right", "back_left"):
    assert mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_CAMERA, cam) >= 0, cam
  assert mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "pinch") >= 0
  assert m.nmat >= 1
  assert m.nu == 9 and m.nsensor == 2
  assert not np.any(m.geom_type == mujoco.mjtGeom.mjGEOM_CYLINDER)
  assert not np.any(m.geom_type == mujoco.mjtGeom.mjGEOM_MESH)
  ids = scene.SceneIds(m)
  np.testing.assert_allclose(m.body_mass[ids.cube_body], scene.CUBE_MASS, rtol=1e-6)
  np.testing.assert_allclose(m.geom_size[ids.cube_geom], scene.CUBE_HALF, rtol=1e-6)
  np.testing.assert_allclose(m.jnt_range[ids.arm_joint], [l[3] for l in scene.SAWYER_LINKS])


def test_home_pose_puts_pinch_over_basket_pointing_down():
  m = _model()
  d = mujoco.MjData(m)
  ids = scene.SceneIds(m)
  d.qpos[ids.arm_qpos] = scene.HOME_QPOS
  mujoco.mj_forward(m, d)
  np.testing.assert_allclose(d.site_xpos[ids.pinch_site], [0.6, 0.0, 0.25], atol=2e-3)
  np.testing.assert_allclose(d.site_xmat[ids.pinch_site].reshape(3, 3)[:, 2], [0, 0, -1], atol=2e-3)


def test_jax_kinematics_matches_mujoco_c():
  m = _model()
  d = mujoco.MjData(m)
  ids = scene.SceneIds(m)
  fk = jax.jit(kinematics.pinch_pose)
  rng = np.random.default_rng(0)
  for _ in range(5):
    q = rng.uniform(scene.SceneRanges.lo, scene.SceneRanges.hi).astype(np.float32)
    d.qpos[ids.arm_qpos] = q
    mujoco.mj_forward(m, d)
    pos, rot = fk(jnp.asarray(q))
    np.testing.assert_allclose(pos, d.site_xpos[ids.pinch_site], atol=1e-5)
    np.testing.assert_allclose(rot, d.site_xmat[ids.pinch_site].reshape(3, 3), atol=1e-5)


def test_ik_reaches_targets():
  ik = jax.jit(kinematics.solve_ik)
  for target, yaw in (([0.55, -0.05, 0.12], 0.3), ([0.66, 0.06, 0.24], -0.7)):
    q = ik(jnp.array(target), jnp.array(yaw))
    pos, rot = kinematics.pinch_pose(q)
    np.testing.assert_allclose(pos, target, atol=1e-4)
    np.testing.assert_allclose(float(kinematics.tool_yaw(rot)), yaw, atol=1e-3)
    np.testing.assert_allclose(rot[:, 2], [0, 0, -1], atol=1e-3)


def test_front_cameras_look_at_the_basket():
  m = _model()
  d = mujoco.MjData(m)
  mujoco.mj_forward(m, d)
  for name in scene.CAMERA_NAMES:
    i = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_CAMERA, name)
    fwd = -d.cam_xmat[i].reshape(3, 3)[:, 2]
    p = d.cam_xpos[i]
    hit = p + (scene.BASKET_CENTER[2] - p[2]) / fwd[2] * fwd
    assert np.all(np.abs(hit[:2] - scene.BASKET_CENTER[:2]) < scene.BASKET_HALF), (name, hit)
    if name.startswith("front"):
      np.testing.assert_allclose(hit[:2], [0.625, np.sign(p[1]) * 0.035], atol=0.01)


def _collides(m, g1, g2):
  return bool((m.geom_contype[g1] & m.geom_conaffinity[g2]) or
              (m.geom_contype[g2] & m.geom_conaffinity[g1]))


def test_collision_pairs_are_pruned():
  m = _model()
  gid = lambda n: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, n)
  cubes = [gid(c + "_geom") for c in scene.CUBE_NAMES]
  grip = [gid("left_pad"), gid("right_pad"), gid("hand_col")]
  floor = gid("floor_col")
  walls = [gid("wall_%s_col" % w) for w in ("xlo", "xhi", "ylo", "yhi")]
  for a, b in itertools.combinations(cubes, 2):
    assert _collides(m, a, b)
  for c in cubes:
    assert _collides(m, c, floor) and all(_collides(m, c, w) for w in walls)
    assert all(_collides(m, c, g) for g in grip)
  for g in grip:
    assert _collides(m, g, floor) and not any(_collides(m, g, w) for w in walls)
  colliding = [i for i in range(m.ngeom) if m.geom_contype[i] or m.geom_conaffinity[i]]
  assert set(colliding) == set(cubes + grip + [floor] + walls)
  # Arm links and visual geoms never collide.
  for i in range(m.ngeom):
    name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, i) or ""
    if name.endswith("_vis") or name == "table":
      assert m.geom_contype[i] == 0 and m.geom_conaffinity[i] == 0, name
