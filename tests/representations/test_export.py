"""Representation exports: float16 params plus meta and ranges, loaded like a checkpoint."""

import json
import os
import subprocess
import sys

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from repmatters import representations
from repmatters.representations import export
from repmatters.representations import ranges
from repmatters.representations import train

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
TINY_VAE = {"filters": [4, 4, 4, 4], "hidden": 8}
SELECTION = {"small": [3, 0], "medium": list(range(16))}


@pytest.fixture(scope="module")
def workdir(tmp_path_factory):
  """A disentangled beta-VAE checkpoint (32 latents, a small / medium selection) at 16 px with
  its small range saved beside it, as train_representation.py and embedding_range.py leave it."""
  path = str(tmp_path_factory.mktemp("vae_dis"))
  rep = representations.make("beta_vae_disentangled", "full", image_size=16, **TINY_VAE)
  sample = {"images": jnp.zeros((1, 16, 16, 3), jnp.uint8)}
  state = train.create_train_state(rep, jax.random.PRNGKey(3), sample)
  meta = {"name": rep.name, "size": "full", "image_size": 16, "overrides": TINY_VAE,
          "selection": SELECTION, "data": {"dataset_dir": "", "camera": "front_left"}}
  ckpt = train.Checkpointer(train.checkpoint_dir(path))
  ckpt.save(state, meta)
  ckpt.close()
  ranges.save_range(path, "small", [-1.0, -2.0], [1.0, 2.0])
  return path


IMAGES = np.random.default_rng(0).integers(0, 255, (5, 16, 16, 3), dtype=np.uint8)


def test_export_loads_like_the_checkpoint(workdir, tmp_path):
  out = str(tmp_path / "export")
  info = export.export(workdir, out)
  assert sorted(os.listdir(out)) == ["meta.json", "params.npz", "range_small.json"]
  assert info["checkpoint_step"] == 0 and info["float16_leaves"] == info["leaves"] > 0
  assert info["ranges"] == ["range_small.json"]
  with np.load(os.path.join(out, "params.npz")) as f:
    assert all(f[k].dtype == np.float16 for k in f.files)
  for size in ("full", "small", "medium"):
    rep_c, params_c = representations.load("beta_vae_disentangled", workdir, size=size)
    rep_e, params_e = representations.load("beta_vae_disentangled", out, size=size)
    assert rep_e.dim == rep_c.dim and rep_e.selection == rep_c.selection
    assert all(x.dtype == jnp.float32 for x in jax.tree.leaves(params_e))
    z_c = np.asarray(rep_c.encode(params_c, IMAGES))
    z_e = np.asarray(rep_e.encode(params_e, IMAGES))
    # float16 keeps ~3 decimal digits of each weight: the embedding moves by far less than its
    # own spread
    np.testing.assert_allclose(z_e, z_c, atol=2e-3 * max(1.0, np.abs(z_c).max()))
  rep_e, _ = representations.load("beta_vae_disentangled", out, size="small")
  np.testing.assert_array_equal(rep_e.z_min, [-1.0, -2.0])
  meta = train.load_meta(out)
  assert meta["selection"] == SELECTION and meta["export"]["source"] == os.path.abspath(workdir)


def test_export_errors_name_the_problem(workdir, tmp_path):
  with pytest.raises(FileNotFoundError, match="no checkpoint under"):
    export.export(str(tmp_path / "nothing"), str(tmp_path / "out"))
  out = str(tmp_path / "export")
  export.export(workdir, out)
  with pytest.raises(ValueError, match="holds 'beta_vae_disentangled', not 'monet'"):
    representations.load("monet", out)
  with pytest.raises(ValueError, match="export of one step"):
    train.load_representation(out, step=3)
  with np.load(os.path.join(out, "params.npz")) as f:
    arrays = {k: f[k] for k in f.files}
  key = sorted(arrays)[0]
  np.savez(os.path.join(out, "params.npz"), **dict(arrays, **{key: arrays[key][..., :1]}))
  with pytest.raises(ValueError, match="has shape"):
    train.load_representation(out)
  np.savez(os.path.join(out, "params.npz"), **dict(arrays, extra=np.zeros(2)))
  with pytest.raises(ValueError, match="leaves the model lacks"):
    train.load_representation(out)
  with open(os.path.join(out, "params.npz"), "w") as f:
    f.write("not a zip")
  with pytest.raises(ValueError, match="is not a representation export"):
    train.load_representation(out)


def test_export_binary(workdir, tmp_path):
  out = str(tmp_path / "bin_export")
  cmd = [sys.executable, os.path.join(REPO, "experiments", "export_representation.py"),
         "--workdir=" + workdir, "--out_dir=" + out]
  done = subprocess.run(cmd, capture_output=True, text=True, check=True, cwd=REPO)
  info = json.loads(done.stdout.strip().splitlines()[-1])
  assert info["name"] == "beta_vae_disentangled" and info["bytes"] == os.path.getsize(
      os.path.join(out, "params.npz"))
  same = subprocess.run(cmd[:2] + ["--workdir=" + workdir, "--out_dir=" + workdir],
                        capture_output=True, text=True, cwd=REPO)
  assert same.returncode != 0 and "must differ" in same.stderr
