"""experiments/render_cameras.py runs and writes the camera grid."""

import os
import pathlib
import subprocess
import sys

import numpy as np
from PIL import Image

ROOT = pathlib.Path(__file__).resolve().parents[2]


def test_render_cameras_writes_grid(tmp_path):
  out = tmp_path / "grid.png"
  env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
  subprocess.run([sys.executable, str(ROOT / "experiments" / "render_cameras.py"),
                  "--out=%s" % out, "--states=2", "--shadows=false"],
                 check=True, env=env, cwd=tmp_path, timeout=300)
  im = np.asarray(Image.open(out))
  # 7 columns of 128 px tiles, 2 rows, with labels and gaps
  assert im.shape[0] > 2 * 128 and im.shape[1] > 7 * 128 and im.shape[2] == 3
  tile = im[20:140, 8:120]  # first camera of the first state
  assert tile.std() > 10  # an actual picture, not a blank tile
