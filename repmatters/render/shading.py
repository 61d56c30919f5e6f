"""Ambient + Lambert shading from the model's lights, with optional hard shadows.

Matches what MuJoCo Warp's renderer does without textures or specular highlights:
colour = base * (emission + ambient + sum_l diffuse_l * max(0, n.L_l) * att_l * vis_l),
where ambient sums every active light's ambient and the headlight's; the headlight
(when `visual/headlight` is active) is a directional light along the camera's view
and never casts shadows; att_l is 1 / (a0 + a1 d + a2 d^2) for point and spot lights,
times (cos theta)^exponent inside a spot's cutoff cone and 0 outside; vis_l is 0
where a shadow ray (hard shadows) toward a castshadow light is blocked.
"""

import jax.numpy as jnp
import mujoco
import numpy as np

from repmatters.render import raycast

NO_LIGHT_AMBIENT = 0.3  # MuJoCo Warp's fallback ambient when the model has no light at all
SHADOW_BIAS = 1e-4  # shadow rays start this far off the surface along the normal


def base_colors(mj_model: mujoco.MjModel, mjx_model, geoms: raycast.GeomSet):
  """Per visible geom: rgb f[Gv, 3] and emission f[Gv]."""
  rgba = raycast.geom_rgba(mj_model, mjx_model.geom_rgba, mjx_model.mat_rgba, xnp=jnp)
  rgb = rgba[geoms.ids, :3]
  matid = np.asarray(mj_model.geom_matid)[geoms.ids]
  if mj_model.nmat:
    emission = jnp.where(jnp.asarray(matid >= 0),
                         mjx_model.mat_emission[np.clip(matid, 0, None)], 0.0)
  else:
    emission = jnp.zeros(geoms.size)
  return rgb, emission


def shade(mj_model: mujoco.MjModel, mjx_model, geoms: raycast.GeomSet,
          scene: raycast.Scene, light_pos, light_dir, t, k, direction, normal,
          shadows: bool, layout: str, background=(0.0, 0.0, 0.0)):
  """Pixel colours in [0, 1].

  Args:
    mj_model: static model (light types, headlight).
    mjx_model: MJX model (colours and light parameters, possibly randomised).
    geoms, scene: as for raycast.cast.
    light_pos, light_dir: f[C, L, 3] light poses in camera frames.
    t, k: f[C, P], int32[C, P] primary hits.
    direction: tuple of f[C, P] unit ray directions; normal: tuple of f[C, P].
    shadows: cast a shadow ray per castshadow light.
    layout: raycast layout for the shadow rays.
    background: rgb of pixels that hit nothing.

  Returns:
    f[C, P, 3].
  """
  rgb, emission = base_colors(mj_model, mjx_model, geoms)
  kc = jnp.maximum(k, 0)
  base = rgb[kc]  # [C, P, 3]
  light = jnp.broadcast_to(emission[kc][..., None], base.shape)
  hit = jnp.isfinite(t)
  ts = jnp.where(hit, t, 0.0)
  point = tuple(ts * direction[i] for i in range(3))
  n = normal

  hl = mj_model.vis.headlight
  if mj_model.nlight == 0 and not hl.active:
    light = light + NO_LIGHT_AMBIENT
  if hl.active:
    light = light + jnp.asarray(hl.ambient, jnp.float32)
    light = light + jnp.asarray(hl.diffuse, jnp.float32) * jnp.maximum(n[2], 0.0)[..., None]

  for l in range(mj_model.nlight):
    active = mjx_model.light_active[l].astype(jnp.float32)
    light = light + active * mjx_model.light_ambient[l]
    ltype = int(mj_model.light_type[l])
    ldir = tuple(light_dir[:, l, i][:, None] for i in range(3))  # [C, 1]
    if ltype == int(mujoco.mjtLightType.mjLIGHT_DIRECTIONAL):
      lvec = tuple(jnp.broadcast_to(-x, ts.shape) for x in ldir)
      dist = jnp.full(ts.shape, jnp.inf)
      att = jnp.ones_like(ts)
    else:
      lrel = tuple(light_pos[:, l, i][:, None] - point[i] for i in range(3))
      dist = jnp.sqrt(raycast._dot(lrel, lrel))
      inv = 1.0 / jnp.maximum(dist, 1e-9)
      lvec = tuple(x * inv for x in lrel)
      a = mjx_model.light_attenuation[l]
      att = 1.0 / (a[0] + a[1] * dist + a[2] * dist * dist)
      if ltype == int(mujoco.mjtLightType.mjLIGHT_SPOT):
        cos = -raycast._dot(lvec, ldir)
        cutoff = jnp.cos(jnp.deg2rad(mjx_model.light_cutoff[l]))
        att = att * jnp.where(cos >= cutoff,
                              jnp.power(jnp.maximum(cos, 0.0), mjx_model.light_exponent[l]), 0.0)
    ndotl = jnp.maximum(raycast._dot(n, lvec), 0.0)
    weight = ndotl * att * active
    if shadows and mj_model.light_castshadow[l]:
      origin = tuple(point[i] + SHADOW_BIAS * n[i] for i in range(3))
      max_t = jnp.where(jnp.isinf(dist), jnp.inf, dist - 1e-3)
      occluded = raycast.cast(geoms, scene, origin, lvec, layout=layout, any_within=max_t)
      weight = jnp.where(occluded, 0.0, weight)
    light = light + weight[..., None] * mjx_model.light_diffuse[l]

  color = jnp.clip(base * light, 0.0, 1.0)
  return jnp.where(hit[..., None], color, jnp.asarray(background, jnp.float32))
