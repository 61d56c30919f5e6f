"""Pixel convention against MuJoCo's own OpenGL renderer (mujoco.Renderer on EGL).

The mj_ray tests share the renderer's pixel rays; this checks those rays themselves:
segmentation and planar depth from mujoco.Renderer must match pixel for pixel (up to
rasterised silhouettes). mujoco.Renderer runs in a subprocess with MUJOCO_GL=egl; the
test is skipped where no EGL context can be made.
"""

import os
import pathlib
import subprocess
import sys

import jax
import mujoco
from mujoco import mjx
import numpy as np
import pytest

from repmatters import render
from repmatters.render import camera
from repmatters.render import testing
from repmatters.sim import scene

ROOT = pathlib.Path(__file__).resolve().parents[2]
H = W = 32

_GL_SCRIPT = """
import sys
import mujoco, numpy as np
m = mujoco.MjModel.from_binary_path(sys.argv[1])
z = np.load(sys.argv[2])
out = {}
with mujoco.Renderer(m, %d, %d) as r:
  for key in z.files:
    d = mujoco.MjData(m)
    d.qpos[:] = z[key]
    mujoco.mj_forward(m, d)
    for c in range(m.ncam):
      r.update_scene(d, camera=c)
      r.enable_segmentation_rendering(); out["seg_%%s_%%d" %% (key, c)] = r.render()
      r.disable_segmentation_rendering()
      r.enable_depth_rendering(); out["dep_%%s_%%d" %% (key, c)] = r.render()
      r.disable_depth_rendering()
np.savez(sys.argv[3], **out)
""" % (H, W)


def _opengl(model, states, tmp_path):
  xml = tmp_path / "model.mjb"
  mujoco.mj_saveModel(model, str(xml), None)
  np.savez(tmp_path / "states.npz", **{"s%d" % i: d.qpos for i, d in enumerate(states)})
  script = tmp_path / "gl.py"
  script.write_text(_GL_SCRIPT)
  env = dict(os.environ, MUJOCO_GL="egl")
  proc = subprocess.run([sys.executable, str(script), str(xml), str(tmp_path / "states.npz"),
                         str(tmp_path / "gl.npz")], env=env, capture_output=True, text=True,
                        timeout=300, cwd=tmp_path)
  if proc.returncode != 0:
    pytest.skip("no OpenGL (EGL) context: " + proc.stderr.strip().splitlines()[-1][:200])
  return np.load(tmp_path / "gl.npz")


@pytest.mark.parametrize("which", ["basket", "test_scene"])
def test_matches_mujoco_opengl_renderer(which, tmp_path):
  if which == "basket":
    model = scene.build_mj_model()
    sampler = lambda d, r: testing.random_basket_state(model, d, r, spread=0.6)
  else:
    model = testing.test_model()
    sampler = lambda d, r: testing.random_state(model, d, r)
  rng = np.random.default_rng(11)
  states = []
  for _ in range(2):
    d = mujoco.MjData(model)
    sampler(d, rng)
    states.append(d)
  gl = _opengl(model, states, tmp_path)
  cams = tuple(range(model.ncam))
  renderer = render.make_renderer(model, cams, H, W, backend="jax")
  frames = jax.jit(jax.vmap(renderer, in_axes=(None, 0)))(
      mjx.put_model(model), testing.batch_data(model, states))
  agree, total, errs = 0, 0, []
  for i in range(len(states)):
    for c in cams:
      seg = gl["seg_s%d_%d" % (i, c)]
      want = np.where(seg[..., 1] == int(mujoco.mjtObj.mjOBJ_GEOM), seg[..., 0], -1)
      got = np.asarray(frames.segmentation[i, c])
      agree += (got == want).sum()
      total += got.size
      cos = -camera.pixel_directions(model.cam_fovy[c], H, W, xnp=np)[..., 2].reshape(H, W)
      both = (got == want) & (want >= 0)
      planar = np.asarray(frames.depth[i, c]) * cos
      errs.append(np.abs(planar - gl["dep_s%d_%d" % (i, c)])[both])
  errs = np.concatenate(errs)
  assert agree / total >= 0.99
  assert np.median(errs) < 1e-4 and np.percentile(errs, 95) < 1e-3
