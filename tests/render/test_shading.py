"""Shading of the JAX renderer: lights, materials, shadows (CPU, small images)."""

import jax
import jax.numpy as jnp
import mujoco
from mujoco import mjx
import numpy as np

from repmatters.render import camera
from repmatters.render import jax_backend
from repmatters.render import raycast
from repmatters.render import shading

H = W = 20

LIT_XML = """
<mujoco>
  <visual><headlight active="1" ambient="0.05 0.05 0.05" diffuse="0.2 0.2 0.2"/></visual>
  <asset><material name="m" rgba="0.6 0.5 0.4 1"/></asset>
  <worldbody>
    <light name="sun" directional="true" dir="0.3 0 -1" diffuse="0.5 0.5 0.5"
           ambient="0.1 0.1 0.1"/>
    <light name="spot" pos="0.2 0.2 0.6" dir="0 0 -1" cutoff="30" exponent="3"
           attenuation="1 0.5 0.2" diffuse="0.4 0.3 0.2"/>
    <light name="bulb" type="point" pos="-0.3 0 0.5" attenuation="1 0 1" diffuse="0.3 0.3 0.3"/>
    <camera name="down" pos="0.05 -0.1 1" xyaxes="1 0 0 0 0.95 0.31" fovy="70"/>
    <geom type="plane" size="0 0 1" material="m"/>
  </worldbody>
</mujoco>
"""


def _render(xml_or_model, cams=(0,), shadows=False, mx=None, qpos=None):
  model = (mujoco.MjModel.from_xml_string(xml_or_model) if isinstance(xml_or_model, str)
           else xml_or_model)
  data = mujoco.MjData(model)
  if qpos is not None:
    data.qpos[:] = qpos
  mujoco.mj_forward(model, data)
  renderer = jax_backend.JaxRenderer(model, cameras=cams, height=H, width=W, shadows=shadows)
  mx = mjx.put_model(model) if mx is None else mx
  return model, data, jax.jit(renderer)(mx, mjx.put_data(model, data))


def _reference_plane_colors(model, data, depth):
  """numpy shading of an upward plane seen by camera 0: f[H*W, 3]."""
  origin, dirs = camera.world_rays(model, data, 0, H, W)
  point = origin + depth.reshape(-1, 1) * dirs
  n = np.array([0.0, 0.0, 1.0])
  base = np.array([0.6, 0.5, 0.4])
  light = np.zeros_like(point)
  hl = model.vis.headlight
  light += hl.ambient + hl.diffuse * max(0.0, n @ data.cam_xmat[0].reshape(3, 3)[:, 2])
  for l in range(model.nlight):
    light += model.light_ambient[l]
    ldir = data.light_xdir[l]
    if model.light_type[l] == mujoco.mjtLightType.mjLIGHT_DIRECTIONAL:
      lvec, att = np.broadcast_to(-ldir, point.shape), np.ones(len(point))
    else:
      rel = data.light_xpos[l] - point
      dist = np.linalg.norm(rel, axis=1)
      lvec = rel / dist[:, None]
      a = model.light_attenuation[l]
      att = 1 / (a[0] + a[1] * dist + a[2] * dist**2)
      if model.light_type[l] == mujoco.mjtLightType.mjLIGHT_SPOT:
        cos = -(lvec @ ldir)
        inside = cos >= np.cos(np.deg2rad(model.light_cutoff[l]))
        att = att * np.where(inside, np.maximum(cos, 0) ** model.light_exponent[l], 0)
    light += (np.maximum(lvec @ n, 0) * att)[:, None] * model.light_diffuse[l]
  return np.clip(base * light, 0, 1)


def test_lambert_directional_spot_point_and_headlight():
  model, data, frame = _render(LIT_XML)
  assert np.all(np.asarray(frame.segmentation) == 0)
  want = _reference_plane_colors(model, data, np.asarray(frame.depth[0]))
  got = np.asarray(frame.rgb[0]).reshape(-1, 3).astype(float)
  assert np.abs(got - 255 * want).max() <= 1.0
  # the spot's cone is partly in view: some pixels are lit by it, some are not
  spot_lit = np.asarray(frame.rgb[0])[..., 0].astype(int)
  assert spot_lit.max() - spot_lit.min() > 20


def test_light_parameters_are_dynamic():
  model = mujoco.MjModel.from_xml_string(LIT_XML)
  mx = mjx.put_model(model)
  _, _, a = _render(model, mx=mx)
  dark = mx.replace(light_diffuse=jnp.zeros_like(mx.light_diffuse),
                    light_active=jnp.zeros_like(mx.light_active))
  _, _, b = _render(model, mx=dark)
  assert np.asarray(b.rgb).astype(int).sum() < 0.5 * np.asarray(a.rgb).astype(int).sum()
  red = mx.replace(mat_rgba=mx.mat_rgba.at[0].set(jnp.array([1.0, 0, 0, 1])))
  _, _, c = _render(model, mx=red)
  assert np.all(np.asarray(c.rgb)[..., 1:] == 0) and np.asarray(c.rgb)[..., 0].min() > 0


SHADOW_XML = """
<mujoco>
  <asset><material name="m" rgba="0.7 0.7 0.7 1"/></asset>
  <worldbody>
    <light name="sun" directional="true" dir="0 0 -1" diffuse="0.6 0.6 0.6" ambient="0.1 0.1 0.1"
           castshadow="true"/>
    <light name="lamp" type="point" pos="0.5 0.5 0.3" diffuse="0.3 0.3 0.3" castshadow="true"/>
    <camera name="side" pos="0.9 0 0.9" xyaxes="0 1 0 -0.7 0 0.7" fovy="60"/>
    <geom name="floor" type="plane" size="0 0 1" material="m"/>
    <geom name="ball" type="sphere" size="0.1" pos="0 0 0.3" rgba="0.2 0.3 0.9 1"/>
    <geom name="lid" type="box" size="0.1 0.1 0.01" pos="0.5 0.5 0.8" rgba="0.9 0.3 0.2 1"/>
  </worldbody>
</mujoco>
"""


def test_hard_shadows():
  model = mujoco.MjModel.from_xml_string(SHADOW_XML)
  mx = mjx.put_model(model)
  _, data, lit = _render(model, shadows=False)
  _, _, shadowed = _render(model, shadows=True)
  # the sun turned off gives the colour of the sun's shadow
  sun = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_LIGHT, "sun")
  no_sun = mx.replace(light_diffuse=mx.light_diffuse.at[sun].set(0.0))
  _, _, dark = _render(model, mx=no_sun)
  origin, dirs = camera.world_rays(model, data, 0, H, W)
  seg = np.asarray(lit.segmentation[0]).ravel()
  point = origin + np.asarray(lit.depth[0]).reshape(-1, 1) * dirs
  floor = seg == 0
  radius = np.linalg.norm(point[:, :2], axis=1)
  under_ball = floor & (radius < 0.08)
  under_lid = floor & np.all(np.abs(point[:, :2] - 0.5) < 0.09, axis=1)
  near_lid = floor & np.all(np.abs(point[:, :2] - 0.5) < 0.12, axis=1)
  rest = floor & (radius > 0.15) & (radius < 1.0) & ~near_lid  # the lamp's ball shadow is further
  assert under_ball.sum() >= 3 and under_lid.sum() >= 3 and rest.sum() > 50
  rgb = lambda f: np.asarray(f.rgb[0]).reshape(-1, 3).astype(int)
  # the ball and the lid block the sun: those pixels get what is left without the sun
  for mask in (under_ball, under_lid):
    assert np.all(rgb(shadowed)[mask].sum(1) < rgb(lit)[mask].sum(1))
    assert np.abs(rgb(shadowed)[mask] - rgb(dark)[mask]).max() <= 1
  # under the lid the lamp still shines: the lid is above the lamp and shadow rays stop there
  assert np.all(rgb(dark)[under_lid].sum(1) > rgb(dark)[rest].sum(1).max())
  np.testing.assert_array_equal(rgb(shadowed)[rest], rgb(lit)[rest])


def test_material_and_rgba_colours():
  model = mujoco.MjModel.from_xml_string("""
  <mujoco>
    <asset><material name="m" rgba="0.1 0.2 0.3 1" emission="0.5"/></asset>
    <worldbody>
      <geom name="a" type="sphere" size="0.1" material="m"/>
      <geom name="b" type="sphere" size="0.1" material="m" rgba="0.9 0.8 0.7 1"/>
      <geom name="c" type="sphere" size="0.1" rgba="0.4 0.5 0.6 1"/>
    </worldbody>
  </mujoco>""")
  mx = mjx.put_model(model)
  geoms = raycast.visible_geoms(model)
  rgb, emission = shading.base_colors(model, mx, geoms)
  np.testing.assert_allclose(rgb, [[0.1, 0.2, 0.3], [0.9, 0.8, 0.7], [0.4, 0.5, 0.6]], atol=1e-6)
  np.testing.assert_allclose(emission, [0.5, 0.5, 0.0])


def test_no_light_falls_back_to_ambient():
  xml = """
  <mujoco>
    <visual><headlight active="0"/></visual>
    <worldbody>
      <camera pos="0 0 1"/>
      <geom type="plane" size="0 0 1" rgba="0.5 1 0.2 1"/>
    </worldbody>
  </mujoco>"""
  _, _, frame = _render(xml)
  want = np.round(255 * shading.NO_LIGHT_AMBIENT * np.array([0.5, 1, 0.2]))
  assert np.abs(np.asarray(frame.rgb[0]).astype(int) - want).max() <= 1
