"""Writes a PNG grid of every camera of the basket cell at 64 and 128 px.

Rows are random states (arm near its home posture with joint noise, fingers and cubes
at random, then mj_forward); columns are the cameras at 128 px, then at 64 px (shown
2x enlarged, nearest neighbour), then the 128 px segmentation of the first camera.

  python experiments/render_cameras.py --out=docs/cameras.png --states=4
"""

import repmatters  # noqa: F401  (sets XLA flags before jax)

import os

from absl import app
from absl import flags
import jax
import mujoco
from mujoco import mjx
import numpy as np
from PIL import Image
from PIL import ImageDraw

from repmatters import render
from repmatters.render import testing
from repmatters.sim import scene

_OUT = flags.DEFINE_string("out", "docs/cameras.png", "output PNG")
_STATES = flags.DEFINE_integer("states", 4, "number of random states (rows)")
_SEED = flags.DEFINE_integer("seed", 0, "random seed")
_SHADOWS = flags.DEFINE_bool("shadows", True, "hard shadows")
_BACKEND = flags.DEFINE_enum("backend", "jax", ["jax", "warp"], "renderer backend")
_SPREAD = flags.DEFINE_float("spread", 0.6, "arm joint noise around home (rad)")

_SIZES = (128, 64)
_LABEL_H = 14


def _seg_colors(seg: np.ndarray) -> np.ndarray:
  """int[H, W] geom ids -> uint8[H, W, 3] (background black)."""
  rng = np.random.default_rng(7)
  table = rng.integers(40, 256, size=(int(seg.max()) + 2, 3)).astype(np.uint8)
  out = table[np.maximum(seg, 0)]
  out[seg < 0] = 0
  return out


def _render_states(mj_model, datas, size):
  cams = scene.CAMERA_NAMES
  n = len(datas)
  renderer = render.make_renderer(mj_model, cameras=cams, height=size, width=size,
                                  shadows=_SHADOWS.value, backend=_BACKEND.value,
                                  num_worlds=n)
  impl = "warp" if _BACKEND.value == "warp" else "jax"
  mx = mjx.put_model(mj_model, impl=impl)
  batch = testing.batch_data(mj_model, datas, impl=impl)
  fn = jax.jit(jax.vmap(renderer, in_axes=(None, 0)))
  frame = fn(mx, batch)
  return np.asarray(frame.rgb), np.asarray(frame.segmentation)  # [N, C, H, W, ...]


def main(argv):
  del argv
  mj_model = scene.build_mj_model()
  rng = np.random.default_rng(_SEED.value)
  datas = []
  for _ in range(_STATES.value):
    d = mujoco.MjData(mj_model)
    testing.random_basket_state(mj_model, d, rng, spread=_SPREAD.value)
    datas.append(d)
  rgb128, seg128 = _render_states(mj_model, datas, 128)
  rgb64, _ = _render_states(mj_model, datas, 64)
  rgb64 = rgb64.repeat(2, axis=2).repeat(2, axis=3)

  cams = scene.CAMERA_NAMES
  ncol = 2 * len(cams) + 1
  tile, gap = 128, 4
  width = ncol * (tile + gap) + gap
  height = _LABEL_H + _STATES.value * (tile + gap) + gap
  canvas = Image.new("RGB", (width, height), (255, 255, 255))
  draw = ImageDraw.Draw(canvas)
  labels = ["%s 128" % c for c in cams] + ["%s 64" % c for c in cams] + ["seg %s" % cams[0]]
  for j, text in enumerate(labels):
    draw.text((gap + j * (tile + gap) + 2, 1), text, fill=(0, 0, 0))
  for i in range(_STATES.value):
    tiles = list(rgb128[i]) + list(rgb64[i]) + [_seg_colors(seg128[i, 0])]
    for j, im in enumerate(tiles):
      canvas.paste(Image.fromarray(im), (gap + j * (tile + gap),
                                         _LABEL_H + gap + i * (tile + gap)))
  os.makedirs(os.path.dirname(_OUT.value) or ".", exist_ok=True)
  canvas.save(_OUT.value)
  print("wrote", _OUT.value, canvas.size)


if __name__ == "__main__":
  app.run(main)
