"""`render.make_renderer` API, batching, and the basket-cell scene against mj_ray."""

import jax
import jax.numpy as jnp
import mujoco
from mujoco import mjx
import numpy as np
import pytest

from repmatters import render
from repmatters.render import testing
from repmatters.sim import scene

H = W = 24


def _states(model, n, seed, sampler):
  rng = np.random.default_rng(seed)
  out = []
  for i in range(n):
    d = mujoco.MjData(model)
    sampler(model, d, rng, i)
    out.append(d)
  return out


def test_api_shapes_vmap_and_poses():
  model = testing.test_model()
  datas = _states(model, 3, 0, lambda m, d, r, i: testing.random_state(m, d, r))
  renderer = render.make_renderer(model, cameras=("front", "wrist"), height=H, width=W + 8,
                                  backend="jax")
  assert isinstance(renderer, render.JaxRenderer)
  mx = mjx.put_model(model)
  batch = testing.batch_data(model, datas)
  frames = jax.jit(jax.vmap(renderer, in_axes=(None, 0)))(mx, batch)
  assert frames.rgb.shape == (3, 2, H, W + 8, 3) and frames.rgb.dtype == jnp.uint8
  assert frames.depth.shape == (3, 2, H, W + 8) and frames.depth.dtype == jnp.float32
  assert frames.segmentation.shape == (3, 2, H, W + 8)
  assert frames.segmentation.dtype == jnp.int32
  # one env from a Poses (all a renderer reads) equals that env of the batch
  dx = mjx.put_data(model, datas[1])
  single = jax.jit(renderer)(mx, render.Poses.from_data(dx))
  for a, b in zip(jax.tree.leaves(single), jax.tree.leaves(frames)):
    np.testing.assert_array_equal(a, b[1])
  frame, out = jax.jit(renderer.render)(mx, dx)  # render() hands the data back
  for a, b in zip(jax.tree.leaves(out), jax.tree.leaves(dx)):
    np.testing.assert_array_equal(a, b)
  # non-square images: the wide one sees more horizontally, same vertical field of view
  square = jax.jit(render.make_renderer(model, ("front",), H, H, backend="jax"))(mx, dx)
  np.testing.assert_array_equal(frame.segmentation[0][:, 4:-4], square.segmentation[0])


def test_backend_choice():
  model = testing.test_model()
  # without num_worlds auto is always jax; with it, warp only where a GPU is
  assert isinstance(render.make_renderer(model, ("top",), 8, 8, backend="auto"),
                    render.JaxRenderer)
  if jax.default_backend() == "cpu":
    assert not render.warp_available()
    assert isinstance(render.make_renderer(model, ("top",), 8, 8, backend="auto", num_worlds=4),
                      render.JaxRenderer)
  with pytest.raises(ValueError):
    render.make_renderer(model, ("top",), 8, 8, backend="opengl")
  with pytest.raises(ValueError):
    render.make_renderer(model, ("nope",), 8, 8)


def _basket_sampler(m, d, rng, i):
  testing.random_basket_state(m, d, rng, spread=None if i % 2 else 0.6)


def test_basket_scene_matches_mj_ray():
  model = scene.build_mj_model()
  datas = _states(model, 4, 1, _basket_sampler)
  renderer = render.make_renderer(model, cameras=scene.CAMERA_NAMES, height=H, width=W,
                                  shadows=True, backend="jax")
  frames = jax.jit(jax.vmap(renderer, in_axes=(None, 0)))(mjx.put_model(model),
                                                          testing.batch_data(model, datas))
  agree, total, err, seen = 0, 0, 0.0, set()
  for i, d in enumerate(datas):
    for c, cam in enumerate(renderer.cam_ids):
      gid, dist = testing.mj_ray_image(model, d, cam, H, W)
      seg = np.asarray(frames.segmentation[i, c])
      depth = np.asarray(frames.depth[i, c])
      agree += (seg == gid).sum()
      total += seg.size
      both = (seg == gid) & (gid >= 0)
      err = max(err, np.abs(depth[both] - dist[both]).max())
      seen |= set(np.unique(seg).tolist())
  assert agree / total >= 0.995
  assert err < 1e-4
  ids = scene.SceneIds(model)
  assert set(ids.cube_geom.tolist()) <= seen  # the cubes are in view
  names = {mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g) or "" for g in seen if g >= 0}
  assert not any(n.endswith("_col") and n != "hand_col" for n in names)  # invisible planes
  assert frames.rgb.dtype == jnp.uint8 and int(frames.rgb.max()) > 100
