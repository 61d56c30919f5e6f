"""Loading a representation checkpoint for use: a mistyped directory is a FileNotFoundError that
creates nothing; a checkpoint of another image size than the requested one is a ValueError naming
both sizes and --image_size."""

import os
import subprocess
import sys

import jax
import pytest

from repmatters import representations
from repmatters.representations import train

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
TINY_VAE = {"filters": [4, 4, 4, 4], "hidden": 8}


def save_tiny_checkpoint(workdir: str, image_size: int = 16) -> None:
  """An (untrained) beta_vae_entangled checkpoint at `image_size` px, as train_representation.py
  writes it."""
  rep = representations.make("beta_vae_entangled", "full", image_size=image_size, **TINY_VAE)
  sample = {"images": jax.numpy.zeros((1, image_size, image_size, 3), jax.numpy.uint8)}
  state = train.create_train_state(rep, jax.random.PRNGKey(0), sample)
  meta = {"name": rep.name, "size": "full", "image_size": image_size, "overrides": TINY_VAE,
          "selection": {}, "data": {"dataset_dir": "", "camera": "front_left"}}
  ckpt = train.Checkpointer(train.checkpoint_dir(workdir))
  ckpt.save(state, meta)
  ckpt.close()


@pytest.fixture(scope="module")
def checkpoint16(tmp_path_factory):
  workdir = str(tmp_path_factory.mktemp("vae16"))
  save_tiny_checkpoint(workdir, 16)
  return workdir


def test_image_size_mismatch_names_both_sizes_and_the_flag(checkpoint16):
  match = "trained on 16 px images, not the requested 32 px: pass --image_size=16"
  with pytest.raises(ValueError, match=match):
    train.load_representation(checkpoint16, image_size=32)
  with pytest.raises(ValueError, match=match):
    representations.load("beta_vae_entangled", checkpoint16, image_size=32)
  rep, _ = train.load_representation(checkpoint16, image_size=16)
  assert rep.image_size == 16
  rep, _ = representations.load("beta_vae_entangled", checkpoint16)   # no size asked: its own
  assert rep.image_size == 16


def test_untrained_models_are_still_built_at_the_asked_size():
  rep, _ = representations.load("random_projection", size="small")
  assert rep.image_size == representations.DEFAULT_IMAGE_SIZE == 64
  rep, _ = representations.load("random_projection", size="small", image_size=24)
  assert rep.image_size == 24


def test_reading_a_missing_directory_creates_nothing(tmp_path):
  typo = tmp_path / "typo"
  with pytest.raises(FileNotFoundError, match="no checkpoint under %s" % typo):
    train.load_representation(str(typo))
  with pytest.raises(FileNotFoundError, match=str(typo)):
    train.load_meta(str(typo))
  with pytest.raises(FileNotFoundError, match=str(typo)):
    representations.load("monet", str(typo))
  assert not typo.exists()
  # An existing workdir without checkpoints/ is not given one either.
  with pytest.raises(FileNotFoundError, match="no checkpoint under"):
    train.load_representation(str(tmp_path))
  assert os.listdir(tmp_path) == []
  # Training still creates its checkpoint directory.
  train.Checkpointer(train.checkpoint_dir(str(typo))).close()
  assert (typo / "checkpoints").is_dir()


def _run(script, *args):
  cmd = [sys.executable, os.path.join(REPO, "experiments", script), *args]
  return subprocess.run(cmd, cwd=REPO, capture_output=True, text=True, timeout=300,
                        env=dict(os.environ, PYTHONPATH=REPO))


def test_evaluate_representation_on_a_missing_workdir_creates_nothing(tmp_path):
  missing = tmp_path / "nonexist"
  out = _run("evaluate_representation.py", f"--workdir={missing}")
  assert out.returncode != 0
  assert "FileNotFoundError: no checkpoint under %s" % missing in out.stderr
  assert not missing.exists()


def test_embedding_range_refuses_another_image_size(checkpoint16, tmp_path):
  out = _run("embedding_range.py", "--model=beta_vae_entangled",
             f"--representation_dir={checkpoint16}", f"--dataset_dir={tmp_path}",
             "--image_size=32")
  assert out.returncode != 0
  assert ("trained on 16 px images, not the requested 32 px: pass --image_size=16"
          in out.stderr), out.stderr[-3000:]
  assert not os.path.exists(os.path.join(checkpoint16, "range_full.json"))
