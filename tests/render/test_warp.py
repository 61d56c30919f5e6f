"""The Warp backend (MuJoCo Warp's renderer, on Warp's CPU device here) against the JAX one."""

import jax
import mujoco
from mujoco import mjx
import numpy as np
import pytest

from repmatters import render
from repmatters.render import testing
from repmatters.sim import scene

mjxw = pytest.importorskip("mujoco.mjx.warp")
if not mjxw.WARP_INSTALLED:
  pytest.skip("warp-lang not installed", allow_module_level=True)

N, H, W = 2, 16, 16


def test_warp_matches_jax_on_the_basket_scene():
  model = scene.build_mj_model()
  rng = np.random.default_rng(5)
  datas = []
  for i in range(N):
    d = mujoco.MjData(model)
    testing.random_basket_state(model, d, rng, spread=0.6 if i == 0 else None)
    datas.append(d)
  cams = scene.CAMERA_NAMES
  jax_r = render.make_renderer(model, cams, H, W, shadows=True, backend="jax")
  warp_r = render.make_renderer(model, cams, H, W, shadows=True, backend="warp", num_worlds=N)
  mx, mxw = mjx.put_model(model), mjx.put_model(model, impl="warp")
  batch, batch_w = testing.batch_data(model, datas), testing.batch_data(model, datas, "warp")
  ref = jax.jit(jax.vmap(jax_r, in_axes=(None, 0)))(mx, batch)

  # Warp Data: the returned Data carries mjx.render's token
  got, out = jax.jit(jax.vmap(warp_r.render, in_axes=(None, 0)))(mxw, batch_w)
  assert out.impl == mjx.Impl.WARP
  assert jax.tree.structure(out) == jax.tree.structure(batch_w)
  # Data of the JAX implementation goes through a Warp Data built from its poses
  got_j = jax.jit(jax.vmap(warp_r, in_axes=(None, 0)))(mx, batch)
  # and the JAX renderer reads Warp Data as well
  ref_w = jax.jit(jax.vmap(jax_r, in_axes=(None, 0)))(mxw, batch_w)

  for frame in (got, got_j, ref_w):
    assert frame.rgb.shape == ref.rgb.shape and frame.rgb.dtype == ref.rgb.dtype
    seg, want = np.asarray(frame.segmentation), np.asarray(ref.segmentation)
    assert (seg == want).mean() >= 0.99
    both = (seg == want) & (want >= 0)
    np.testing.assert_allclose(np.asarray(frame.depth)[both], np.asarray(ref.depth)[both],
                               atol=1e-3)
    diff = np.abs(np.asarray(frame.rgb, int) - np.asarray(ref.rgb, int))[both]
    assert diff.mean() <= 2.0
  assert len(np.unique(np.asarray(ref.segmentation))) >= 8


def test_mat_to_quat_matches_mujoco():
  """warp_backend.mat_to_quat (geom_xmat -> the geom_xquat MuJoCo Warp >= 4.1 reads)."""
  from repmatters.render import warp_backend  # pylint: disable=g-import-not-at-top
  rng = np.random.default_rng(0)
  quats = rng.normal(size=(64, 4))
  # half-turns (trace -1, w = 0) and near them, where the naive formula breaks down
  quats[:6] = [[0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1], [0, 1, 1, 0], [1e-4, 0, 1, 1],
               [1, 0, 0, 0]]
  quats /= np.linalg.norm(quats, axis=-1, keepdims=True)
  mats = np.zeros((len(quats), 9))
  for q, m in zip(quats, mats):
    mujoco.mju_quat2Mat(m, q)
  got = np.asarray(warp_backend.mat_to_quat(mats.reshape(-1, 3, 3).astype(np.float32)))
  want = quats * np.where(quats[:, :1] < 0, -1.0, 1.0)
  # q and -q are the same rotation (w = 0 leaves the sign free)
  err = np.minimum(np.abs(got - want).max(-1), np.abs(got + want).max(-1))
  assert err.max() < 1e-5
