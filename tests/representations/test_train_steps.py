"""K optimiser steps in one scanned call equal K single-step calls on the same batches."""

import jax
import numpy as np
import pytest

from repmatters import representations
from repmatters.representations import synthetic
from repmatters.representations import train


def test_scanned_steps_equal_single_steps():
  rep = representations.make("beta_vae_disentangled", "full", image_size=16)
  source = synthetic.MovingSquares(image_size=16, batch_size=6, pairs=False, seed=0)
  frames = train.device_batch(next(source))  # 3 steps of 2 frames
  stacked = train.stack_batches(frames, 3)
  assert stacked["images"].shape == (3, 2, 16, 16, 3)
  state = train.create_train_state(rep, jax.random.PRNGKey(0), frames)
  copy = lambda s: jax.tree.map(lambda x: x.copy(), s)
  single = train.make_train_step(rep)
  one_by_one = copy(state)
  for k in range(3):
    one_by_one, last = single(one_by_one, {"images": stacked["images"][k]})
  scanned, metrics = train.make_train_steps(rep, 3)(copy(state), stacked)
  assert int(scanned.step) == int(one_by_one.step) == 3
  for a, b in zip(jax.tree.leaves(scanned.params), jax.tree.leaves(one_by_one.params)):
    np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=2e-5, atol=1e-6)
  np.testing.assert_allclose(float(metrics["loss"]), float(last["loss"]), rtol=1e-5)


def test_bad_step_counts_are_rejected():
  rep = representations.make("beta_vae_disentangled", "full", image_size=16)
  with pytest.raises(ValueError, match="num_steps"):
    train.make_train_steps(rep, 0)
  with pytest.raises(ValueError, match="does not split"):
    train.stack_batches({"images": np.zeros((5, 16, 16, 3), np.uint8)}, 2)
