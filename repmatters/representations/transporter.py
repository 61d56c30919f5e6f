"""Transporter (Kulkarni et al. 2019), following the public reference implementation.

Feature encoder Phi and keypoint encoder Psi: the same shape, separate weights:
convs (32, 32, 64, 128) / strides (1, 1, 2, 1) / kernels (7, 3, 3, 3), each with
instance norm and ReLU (the reference notes instance/layer norm is more stable than
the batch norm of the submission). Psi ends in a 1x1 conv to K keypoint maps; a
keypoint's (x, y) is the softmax expectation, per axis, of the map averaged over
the other axis, on linspace(-1, 1) over the feature grid; its heatmap is
exp(-|p - mu|^2 / std^2) with std 0.1. The source frame's features and keypoints
are under stop_gradient; for each keypoint k in turn
  f <- (1 - h_s,k)(1 - h_t,k) f + h_t,k Phi(target),   starting from f = Phi(source).
A refine net (the reference decoder: 3x3 convs, x2 upsampling, halving filters)
maps f to the target frame, with an L2 loss on images in [-0.5, 0.5].
Adam 1e-3 decayed by 0.95 every 100k steps (staircase), gradient norm clipped at 1.

Embedding: the K keypoints of a single frame as (x_0, y_0, x_1, y_1, ...) in
[-1, 1]; x grows to the right, y downwards (`keypoints_to_pixels` maps to pixels).
"""

from typing import Sequence

import flax.linen as nn
import jax
import jax.numpy as jnp
import numpy as np
import optax

from repmatters.representations import interface
from repmatters.representations import layers


class ConvEncoder(nn.Module):
  filters: Sequence[int] = (32, 32, 64, 128)
  strides: Sequence[int] = (1, 1, 2, 1)
  kernels: Sequence[int] = (7, 3, 3, 3)

  @nn.compact
  def __call__(self, x):  # x: f32[B, H, W, 3]
    for f, s, k in zip(self.filters, self.strides, self.kernels):
      x = nn.Conv(f, (k, k), strides=(s, s), padding="SAME")(x)
      x = nn.relu(layers.InstanceNorm()(x))
    return x  # [B, H/2, W/2, filters[-1]]


def keypoint_centres(maps: jax.Array) -> jax.Array:
  """maps f32[B, h, w, K] -> (x, y) centres f32[B, K, 2] in [-1, 1]."""
  _, h, w, _ = maps.shape
  px = jax.nn.softmax(jnp.mean(maps, axis=1), axis=1)  # [B, w, K]
  py = jax.nn.softmax(jnp.mean(maps, axis=2), axis=1)  # [B, h, K]
  x = jnp.einsum("bwk,w->bk", px, jnp.linspace(-1.0, 1.0, w))
  y = jnp.einsum("bhk,h->bk", py, jnp.linspace(-1.0, 1.0, h))
  return jnp.stack([x, y], axis=-1)


def gaussian_heatmaps(centres: jax.Array, height: int, width: int, std: float) -> jax.Array:
  """centres f32[B, K, 2] (x, y) -> heatmaps f32[B, h, w, K]."""
  grid = layers.coordinate_grid(height, width)  # [h, w, 2] (x, y)
  d2 = jnp.sum((grid[None, :, :, None, :] - centres[:, None, None, :, :]) ** 2, axis=-1)
  return jnp.exp(-d2 / std ** 2)


class RefineNet(nn.Module):
  """Features at 1/2^n resolution -> image; the reference decoder's layout."""
  out_size: int
  initial_filters: int = 128
  out_channels: int = 3

  @nn.compact
  def __call__(self, x):  # x: f32[B, h, w, C]
    height = x.shape[1]
    filters = self.initial_filters
    while True:
      x = nn.relu(layers.InstanceNorm()(nn.Conv(filters, (3, 3), padding="SAME")(x)))
      if height >= self.out_size:
        return nn.Conv(self.out_channels, (3, 3), padding="SAME")(x)  # [B, H, W, 3]
      x = nn.relu(layers.InstanceNorm()(nn.Conv(filters, (3, 3), padding="SAME")(x)))
      x = layers.upsample2(x, method="bilinear")
      height *= 2
      if filters >= 8:
        filters //= 2


class Transporter(nn.Module):
  image_size: int
  num_keypoints: int = 10
  std: float = 0.1
  filters: Sequence[int] = (32, 32, 64, 128)
  strides: Sequence[int] = (1, 1, 2, 1)
  kernels: Sequence[int] = (7, 3, 3, 3)
  refine_filters: int = 128

  def setup(self):
    self.features = ConvEncoder(self.filters, self.strides, self.kernels)
    self.keypoint_encoder = ConvEncoder(self.filters, self.strides, self.kernels)
    self.keypoint_head = nn.Conv(self.num_keypoints, (1, 1))
    self.refine = RefineNet(self.image_size, self.refine_filters)

  def keypoints(self, x):
    """x f32[B, H, W, 3] -> centres f32[B, K, 2], heatmaps f32[B, h, w, K]."""
    maps = self.keypoint_head(self.keypoint_encoder(x))
    centres = keypoint_centres(maps)
    return centres, gaussian_heatmaps(centres, maps.shape[1], maps.shape[2], self.std)

  def __call__(self, source, target):  # f32[B, H, W, 3] each
    f_s = jax.lax.stop_gradient(self.features(source))
    kp_s, h_s = jax.tree.map(jax.lax.stop_gradient, self.keypoints(source))
    f_t = self.features(target)
    kp_t, h_t = self.keypoints(target)
    f = f_s
    for k in range(self.num_keypoints):
      hs, ht = h_s[..., k:k + 1], h_t[..., k:k + 1]
      f = (1.0 - hs) * (1.0 - ht) * f + ht * f_t
    return {"reconstruction": self.refine(f), "keypoints_source": kp_s,
            "keypoints_target": kp_t, "heatmaps_target": h_t}


def feature_size(image_size: int, strides: Sequence[int] = (1, 1, 2, 1)) -> int:
  return image_size // int(np.prod(strides))


def keypoints_to_pixels(z: jax.Array, image_size: int, feature: int) -> jax.Array:
  """Embedding f32[B, 2K] (or [B, K, 2]) in [-1, 1] -> pixel (x, y) f32[B, K, 2].

  Keypoint -1 / +1 are the centres of the first / last feature cell; a feature
  cell of stride s = image_size / feature covers s pixels. Pixel (row i, col j)
  is centred at (j + 0.5, i + 0.5).
  """
  kp = jnp.asarray(z).reshape(z.shape[0], -1, 2)
  stride = image_size / feature
  cell = (kp + 1.0) * 0.5 * (feature - 1)
  return stride * (cell + 0.5)


def make(size: str = "full", image_size: int = 128, num_keypoints: int = 10, std: float = 0.1,
         filters=(32, 32, 64, 128), strides=(1, 1, 2, 1), kernels=(7, 3, 3, 3),
         refine_filters: int = 128, learning_rate: float = 1e-3, decay_rate: float = 0.95,
         decay_steps: int = 100_000, clip_norm: float = 1.0) -> interface.Representation:
  interface.check_size(size)
  model = Transporter(image_size, num_keypoints, std, tuple(filters), tuple(strides),
                      tuple(kernels), refine_filters)

  def to_model(images):
    return interface.to_float(images) - 0.5

  def init_fn(rng, images):
    x = to_model(images)
    return model.init(rng, x, x)

  def encode_fn(params, images):
    centres, _ = model.apply(params, to_model(images), method=Transporter.keypoints)
    return centres.reshape(centres.shape[0], -1)  # [B, 2K] (x0, y0, x1, y1, ...)

  def loss_fn(params, batch, rng):
    del rng
    target = to_model(batch["target"])
    out = model.apply(params, to_model(batch["source"]), target)
    mse = jnp.mean((out["reconstruction"] - target) ** 2)
    return mse, {"mse": mse}

  def outputs_fn(params, batch, rng):
    del rng
    if "source" in batch:
      source, target = to_model(batch["source"]), to_model(batch["target"])
    else:
      source = target = to_model(batch["images"])
    out = model.apply(params, source, target)
    return {"images": target + 0.5, "source": source + 0.5,
            "reconstruction": jnp.clip(out["reconstruction"] + 0.5, 0.0, 1.0),
            "keypoints": out["keypoints_target"],
            "keypoints_source": out["keypoints_source"],
            "heatmaps": out["heatmaps_target"]}

  def optimizer_fn():
    schedule = optax.exponential_decay(learning_rate, decay_steps, decay_rate, staircase=True)
    return optax.chain(optax.clip_by_global_norm(clip_norm), optax.adam(schedule))

  config = dict(num_keypoints=num_keypoints, std=std, filters=list(filters),
                strides=list(strides), kernels=list(kernels), refine_filters=refine_filters,
                learning_rate=learning_rate, decay_rate=decay_rate, decay_steps=decay_steps,
                clip_norm=clip_norm, image_size=image_size,
                feature_size=feature_size(image_size, strides))
  full_dim = 2 * num_keypoints
  needs_selection = size != "full"
  return interface.Representation(
      name="transporter", size=size,
      dim=interface.SIZE_DIMS[size] if needs_selection else full_dim, full_dim=full_dim,
      trainable=True, paired=True, image_size=image_size, config=config, init_fn=init_fn,
      encode_fn=encode_fn, loss_fn=loss_fn, outputs_fn=outputs_fn, optimizer_fn=optimizer_fn,
      dim_names=tuple(f"kp{k}_{a}" for k in range(num_keypoints) for a in "xy"),
      needs_selection=needs_selection)
