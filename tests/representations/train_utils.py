"""Helpers of the training tests: a few optimiser steps on one fixed batch."""

import jax
import jax.numpy as jnp

from repmatters.representations import synthetic
from repmatters.representations import train


def fixed_batch(rep, size=32, batch_size=4, seed=0):
  src = synthetic.MovingSquares(image_size=size, batch_size=batch_size, pairs=rep.paired, seed=seed)
  return train.device_batch(src.sample())


def loss_before_after(rep, steps, batch):
  """Loss on `batch` (fixed rng) before and after `steps` train steps on it."""
  state = train.create_train_state(rep, jax.random.PRNGKey(0), batch)
  rng = jax.random.PRNGKey(7)
  loss_fn = jax.jit(lambda p: rep.loss(p, batch, rng)[0])
  before = float(loss_fn(state.params))
  step = train.make_train_step(rep)
  for _ in range(steps):
    state, metrics = step(state, batch)
  assert int(state.step) == steps
  assert all(bool(jnp.isfinite(v)) for v in metrics.values())
  return before, float(loss_fn(state.params))
