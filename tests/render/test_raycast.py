"""The JAX ray caster against MuJoCo C (`mju_rayGeom`, `mj_ray`) on CPU."""

import jax
import jax.numpy as jnp
import mujoco
from mujoco import mjx
import numpy as np
import pytest

from repmatters.render import camera
from repmatters.render import jax_backend
from repmatters.render import raycast
from repmatters.render import testing

H = W = 24
CAMS = ("front", "top", "wrist")


def _random_rotation(rng):
  q = rng.normal(size=4)
  q /= np.linalg.norm(q)
  mat = np.zeros(9)
  mujoco.mju_quat2Mat(mat, q)
  return mat.reshape(3, 3)


def _rays(rng, n, inside: bool):
  """Rays around a geom at the origin: from outside aimed near it, or from inside."""
  if inside:
    pnt = rng.uniform(-0.02, 0.02, (n, 3))
  else:
    pnt = rng.normal(size=(n, 3))
    pnt *= rng.uniform(0.5, 1.5, (n, 1)) / np.linalg.norm(pnt, axis=1, keepdims=True)
  target = rng.uniform(-0.25, 0.25, (n, 3))
  vec = target - pnt
  return pnt, vec / np.linalg.norm(vec, axis=1, keepdims=True)


@pytest.mark.parametrize("gtype,size,inside", [
    (raycast.SPHERE, (0.15, 0, 0), False),
    (raycast.SPHERE, (0.15, 0, 0), True),
    (raycast.ELLIPSOID, (0.2, 0.1, 0.07), False),
    (raycast.ELLIPSOID, (0.2, 0.1, 0.07), True),
    (raycast.CAPSULE, (0.06, 0.15, 0), False),
    (raycast.BOX, (0.2, 0.05, 0.12), False),
    (raycast.BOX, (0.2, 0.05, 0.12), True),
    (raycast.PLANE, (0.2, 0.1, 0.01), False),
    (raycast.PLANE, (0.0, 0.0, 0.01), False),
])
def test_primitive_matches_mju_ray_geom(gtype, size, inside):
  rng = np.random.default_rng(gtype * 10 + inside)
  n = 2000
  pos = rng.uniform(-0.1, 0.1, 3)
  rot = _random_rotation(rng)
  pnt, vec = _rays(rng, n, inside)
  pnt = pnt + pos
  want = np.array([mujoco.mju_rayGeom(pos, rot.ravel(), np.asarray(size, float), p, v, gtype)
                   for p, v in zip(pnt, vec)])
  p_local = tuple(jnp.asarray(x, jnp.float32) for x in ((pnt - pos) @ rot).T)
  v_local = tuple(jnp.asarray(x, jnp.float32) for x in (vec @ rot).T)
  s = tuple(jnp.full((n,), x, jnp.float32) for x in size)
  got = np.asarray(raycast._hit(gtype, s, p_local, v_local, bounded=size[0] > 0))
  hit_want, hit_got = want >= 0, np.isfinite(got)
  assert 0.05 < hit_want.mean() and (inside or hit_want.mean() < 0.95)  # hits and misses
  assert (hit_want == hit_got).mean() >= 0.998
  both = hit_want & hit_got
  np.testing.assert_allclose(got[both], want[both], atol=1e-4)


def _renderer(model, layout="dense", shadows=False):
  return jax_backend.JaxRenderer(model, cameras=CAMS, height=H, width=W, layout=layout,
                                 shadows=shadows)


def test_matches_mj_ray_on_random_states():
  model = testing.test_model()
  data = mujoco.MjData(model)
  mx = mjx.put_model(model)
  renderer = _renderer(model)
  fn = jax.jit(renderer.__call__)
  rng = np.random.default_rng(0)
  agree, total, errs, seen, normal_ok = 0, 0, [], set(), []
  for _ in range(3):
    testing.random_state(model, data, rng)
    frame = fn(mx, mjx.put_data(model, data))
    t, k, scene, d, _ = jax.jit(renderer.cast)(mx, mjx.put_data(model, data))
    normal = np.stack(raycast.surface_normal(renderer.geoms, scene, t, k, d), -1)  # [C, P, 3]
    for c, cam in enumerate(renderer.cam_ids):
      gid, dist = testing.mj_ray_image(model, data, cam, H, W)
      seg = np.asarray(frame.segmentation[c])
      depth = np.asarray(frame.depth[c])
      agree += (seg == gid).sum()
      total += seg.size
      both = (seg == gid) & (gid >= 0)
      errs.append(np.abs(depth[both] - dist[both]).max())
      assert np.all(depth[gid < 0] == 0)
      seen |= set(np.unique(gid).tolist())
      # normals against mj_ray's, in the camera frame
      origin, dirs = camera.world_rays(model, data, cam, H, W)
      xmat = data.cam_xmat[cam].reshape(3, 3)
      for p in np.nonzero(both.ravel())[0][::7]:
        nrm = np.zeros(3)
        mujoco.mj_ray(model, data, origin, dirs[p], np.uint8([1, 1, 1, 0, 0, 0]), 1, -1,
                      np.zeros(1, np.int32), nrm)
        normal_ok.append(np.dot(xmat.T @ nrm, normal[c, p]) > 0.999)
  assert agree / total >= 0.995
  assert max(errs) < 1e-4
  assert np.mean(normal_ok) >= 0.99
  assert len(seen) >= 8  # many geoms and types are in view
  names = {mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, i) for i in seen if i >= 0}
  assert not names & {"hidden", "clear", "ghost"}


def test_unrolled_layout_equals_dense():
  model = testing.test_model()
  data = mujoco.MjData(model)
  testing.random_state(model, data, np.random.default_rng(3))
  mx, dx = mjx.put_model(model), mjx.put_data(model, data)
  a = jax.jit(_renderer(model, "dense"))(mx, dx)
  b = jax.jit(_renderer(model, "unrolled"))(mx, dx)
  np.testing.assert_array_equal(a.segmentation, b.segmentation)
  np.testing.assert_allclose(a.depth, b.depth, atol=1e-5)
  assert np.abs(a.rgb.astype(int) - b.rgb.astype(int)).max() <= 1


def test_visible_geoms_filters_groups_and_alpha():
  model = testing.test_model()
  geoms = raycast.visible_geoms(model)
  names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, i) for i in geoms.ids]
  assert "floor" in names and "cube" in names and "knob" in names
  assert not {"hidden", "clear", "ghost"} & set(names)
  assert np.all(np.diff(geoms.ids) > 0)
  # group 3 shown when asked for
  more = raycast.visible_geoms(model, (1, 1, 1, 1, 0, 0))
  assert mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "hidden") in more.ids
  # bounded plane flag
  wall = names.index("wall")
  assert geoms.bounded[wall] and not geoms.bounded[names.index("floor")]


def test_unsupported_geom_type_raises():
  model = mujoco.MjModel.from_xml_string("""
  <mujoco><worldbody><camera name="c" pos="0 0 1"/>
  <geom type="cylinder" size="0.1 0.1"/></worldbody></mujoco>""")
  with pytest.raises(ValueError, match="cylinder|geoms of other types"):
    raycast.visible_geoms(model)
