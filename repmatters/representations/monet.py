"""MONet (Burgess et al. 2019) with the paper's changes (beta = 5, sigma_fg = 0.12).

Attention: a U-Net over (image, log scope) run K-1 times;
  log m_k = log s_k + logsigmoid(a_k), log s_{k+1} = log s_k + logsigmoid(-a_k),
  the last mask is the remaining scope.
Component VAEs on (image, log m_k): one for slot 1 (background), one shared by
slots 2..K. Encoder 4 convs 3x3 stride 2 (32, 32, 64, 64), MLP 256, 16-d latent;
spatial broadcast decoder (tile z to (H+8, W+8), add x/y coordinates, 4 valid
3x3 convs of 32, a 1x1 conv to RGB means and a mask logit).
Loss: -sum_pixels log sum_k m_k N(x; mu_k, sigma_k) + beta * sum_k KL(q(z_k)||p)
  + gamma * KL(m || softmax_k(decoded mask logits)), masks clamped >= 1e-5.
sigma = 0.09 for slot 1 (MONet's sigma_bg) and 0.12 for the others; gamma 0.5
(MONet's value). Optimiser: RMSProp 1e-4 (MONet's; the paper changed only beta
and sigma_fg). The embedding concatenates the slot posterior means, slot 1 first.
"""

import math
from typing import Sequence

import flax.linen as nn
import jax
import jax.numpy as jnp
import optax

from repmatters.representations import interface
from repmatters.representations import layers

MASK_FLOOR = 1e-5


def num_unet_blocks(image_size: int) -> int:
  """Blocks so that the U-Net bottom is 4x4 (64 px: 5 blocks, 128 px: 6)."""
  return int(round(math.log2(image_size / 4))) + 1


class AttentionUNet(nn.Module):
  """U-Net: (image, log scope) -> attention logits a_k."""
  num_blocks: int
  channels: int = 32
  mlp: Sequence[int] = (128, 128)

  @nn.compact
  def __call__(self, x):  # x: f32[B, H, W, 4]
    skips = []
    for i in range(self.num_blocks):
      x = nn.Conv(self.channels, (3, 3), padding="SAME", use_bias=False)(x)
      x = nn.relu(layers.InstanceNorm()(x))
      skips.append(x)
      if i < self.num_blocks - 1:
        x = x[:, ::2, ::2]  # nearest-neighbour down-sampling
    b, h, w, c = x.shape
    y = x.reshape(b, -1)
    for units in self.mlp:
      y = nn.relu(nn.Dense(units)(y))
    y = nn.relu(nn.Dense(h * w * c)(y)).reshape(b, h, w, c)
    for i in reversed(range(self.num_blocks)):
      y = jnp.concatenate([y, skips[i]], axis=-1)
      y = nn.Conv(self.channels, (3, 3), padding="SAME", use_bias=False)(y)
      y = nn.relu(layers.InstanceNorm()(y))
      if i > 0:
        y = layers.upsample2(y)
    return nn.Conv(1, (1, 1))(y)  # [B, H, W, 1]


class AttentionStep(nn.Module):
  """One step of the recurrent attention: log scope -> (next log scope, log mask)."""
  num_blocks: int
  channels: int = 32

  @nn.compact
  def __call__(self, log_scope, x):  # [B, H, W, 1], [B, H, W, 3]
    logits = AttentionUNet(self.num_blocks, self.channels, name="unet")(
        jnp.concatenate([x, log_scope], axis=-1))
    return log_scope + jax.nn.log_sigmoid(-logits), log_scope + jax.nn.log_sigmoid(logits)


class ComponentVAE(nn.Module):
  """(image, log mask) -> posterior; z -> (RGB means, mask logit) by broadcast decoding."""
  latent: int = 16
  enc_filters: Sequence[int] = (32, 32, 64, 64)
  enc_hidden: int = 256
  dec_filters: Sequence[int] = (32, 32, 32, 32)

  def setup(self):
    self.enc_convs = [nn.Conv(f, (3, 3), strides=(2, 2), padding="SAME") for f in self.enc_filters]
    self.enc_hidden_layer = nn.Dense(self.enc_hidden)
    self.enc_out = nn.Dense(2 * self.latent)
    self.dec_convs = [nn.Conv(f, (3, 3), padding="VALID") for f in self.dec_filters]
    self.dec_out = nn.Conv(4, (1, 1))

  def encode(self, x):  # x: f32[N, H, W, 4]
    for conv in self.enc_convs:
      x = nn.relu(conv(x))
    x = nn.relu(self.enc_hidden_layer(x.reshape(x.shape[0], -1)))
    mean, log_var = jnp.split(self.enc_out(x), 2, axis=-1)  # [N, L] each
    return mean, log_var

  def decode(self, z, height: int, width: int):  # z: f32[N, L]
    pad = 2 * len(self.dec_filters)  # each valid 3x3 conv trims 2 pixels
    hb, wb = height + pad, width + pad
    x = jnp.broadcast_to(z[:, None, None, :], (z.shape[0], hb, wb, z.shape[-1]))
    coords = jnp.broadcast_to(layers.coordinate_grid(hb, wb), (z.shape[0], hb, wb, 2))
    x = jnp.concatenate([x, coords], axis=-1)
    for conv in self.dec_convs:
      x = nn.relu(conv(x))
    out = self.dec_out(x)  # [N, H, W, 4]
    return jax.nn.sigmoid(out[..., :3]), out[..., 3:]

  def __call__(self, x, eps):
    mean, log_var = self.encode(x)
    z = mean + jnp.exp(0.5 * log_var) * eps
    rgb, mask_logit = self.decode(z, x.shape[1], x.shape[2])
    return mean, log_var, rgb, mask_logit


class MONet(nn.Module):
  num_slots: int = 6
  latent: int = 16
  unet_blocks: int = 6
  unet_channels: int = 32
  enc_filters: Sequence[int] = (32, 32, 64, 64)
  dec_filters: Sequence[int] = (32, 32, 32, 32)

  def setup(self):
    # One U-Net applied K-1 times: scanned, so it is compiled once.
    self.attention = nn.scan(AttentionStep, variable_broadcast="params",
                             split_rngs={"params": False}, in_axes=nn.broadcast,
                             length=self.num_slots - 1)(self.unet_blocks, self.unet_channels)
    self.vae_bg = ComponentVAE(self.latent, self.enc_filters, 256, self.dec_filters)
    self.vae_fg = ComponentVAE(self.latent, self.enc_filters, 256, self.dec_filters)

  def masks(self, x):
    """x: f32[B, H, W, 3] -> log masks f32[B, K, H, W, 1] (unclamped)."""
    log_scope, log_masks = self.attention(jnp.zeros(x.shape[:3] + (1,), x.dtype), x)
    # log_masks: [K-1, B, H, W, 1]; the last slot takes the remaining scope.
    return jnp.concatenate([jnp.moveaxis(log_masks, 0, 1), log_scope[:, None]], axis=1)

  def _vae_inputs(self, x, log_masks):
    """-> background input [B, H, W, 4], foreground inputs [B*(K-1), H, W, 4]."""
    b, k = log_masks.shape[:2]
    log_masks = jnp.maximum(log_masks, math.log(MASK_FLOOR))
    inputs = jnp.concatenate(
        [jnp.broadcast_to(x[:, None], log_masks.shape[:-1] + (3,)), log_masks], axis=-1)
    return inputs[:, 0], inputs[:, 1:].reshape((b * (k - 1),) + inputs.shape[2:])

  def encode(self, x):
    """x: f32[B, H, W, 3] -> slot posterior means f32[B, K, L]."""
    b = x.shape[0]
    bg, fg = self._vae_inputs(x, self.masks(x))
    mean_bg, _ = self.vae_bg.encode(bg)
    mean_fg, _ = self.vae_fg.encode(fg)
    return jnp.concatenate([mean_bg[:, None], mean_fg.reshape(b, self.num_slots - 1, -1)], axis=1)

  def __call__(self, x, eps):
    """x: f32[B, H, W, 3], eps: f32[B, K, L] -> dict of slot outputs."""
    b, h, w, _ = x.shape
    k = self.num_slots
    log_masks = self.masks(x)
    bg, fg = self._vae_inputs(x, log_masks)
    out_bg = self.vae_bg(bg, eps[:, 0])
    out_fg = self.vae_fg(fg, eps[:, 1:].reshape(b * (k - 1), -1))

    def join(a, f):
      return jnp.concatenate([a[:, None], f.reshape((b, k - 1) + f.shape[1:])], axis=1)

    mean, log_var, rgb, mask_logits = (join(a, f) for a, f in zip(out_bg, out_fg))
    return {"log_masks": log_masks, "mean": mean, "log_var": log_var,  # [B,K,H,W,1], [B,K,L]x2
            "rgb": rgb, "mask_logits": mask_logits}  # [B,K,H,W,3], [B,K,H,W,1]


def monet_loss_terms(x, out, sigmas, beta, gamma):
  """Per-image loss terms. x: f32[B, H, W, 3]; sigmas: f32[K]."""
  log_m = jnp.maximum(out["log_masks"], math.log(MASK_FLOOR))  # [B, K, H, W, 1]
  sig = sigmas[None, :, None, None, None]
  log_px = (-0.5 * ((x[:, None] - out["rgb"]) / sig) ** 2
            - jnp.log(sig) - 0.5 * math.log(2 * math.pi))  # [B, K, H, W, 3]
  log_px = jnp.sum(log_px, axis=-1, keepdims=True)
  nll = -jnp.sum(jax.nn.logsumexp(log_m + log_px, axis=1), axis=(1, 2, 3))  # [B]
  kl_z = 0.5 * jnp.sum(jnp.exp(out["log_var"]) + out["mean"] ** 2 - 1.0 - out["log_var"],
                       axis=(1, 2))  # [B]
  log_mhat = jax.nn.log_softmax(out["mask_logits"], axis=1)
  kl_mask = jnp.sum(jnp.exp(log_m) * (log_m - log_mhat), axis=(1, 2, 3, 4))  # [B]
  loss = nll + beta * kl_z + gamma * kl_mask
  return loss, nll, kl_z, kl_mask


def make(size: str = "full", image_size: int = 128, num_slots: int = 6, latent: int = 16,
         beta: float = 5.0, gamma: float = 0.5, sigma_bg: float = 0.09, sigma_fg: float = 0.12,
         unet_channels: int = 32, enc_filters=(32, 32, 64, 64), dec_filters=(32, 32, 32, 32),
         learning_rate: float = 1e-4) -> interface.Representation:
  interface.check_size(size)
  model = MONet(num_slots, latent, num_unet_blocks(image_size), unet_channels,
                tuple(enc_filters), tuple(dec_filters))
  sigmas = jnp.asarray([sigma_bg] + [sigma_fg] * (num_slots - 1), jnp.float32)

  def init_fn(rng, images):
    x = interface.to_float(images)
    return model.init(rng, x, jnp.zeros((x.shape[0], num_slots, latent)))

  def encode_fn(params, images):
    means = model.apply(params, interface.to_float(images), method=MONet.encode)
    return means.reshape(means.shape[0], -1)  # [B, K*L]

  def loss_fn(params, batch, rng):
    x = interface.to_float(interface.batch_images(batch))
    eps = jax.random.normal(rng, (x.shape[0], num_slots, latent))
    out = model.apply(params, x, eps)
    loss, nll, kl_z, kl_mask = monet_loss_terms(x, out, sigmas, beta, gamma)
    recon = jnp.sum(jnp.exp(out["log_masks"]) * out["rgb"], axis=1)
    return jnp.mean(loss), {"recon_nll": jnp.mean(nll), "kl": jnp.mean(kl_z),
                            "kl_mask": jnp.mean(kl_mask), "mse": jnp.mean((recon - x) ** 2)}

  def outputs_fn(params, batch, rng):
    del rng
    x = interface.to_float(interface.batch_images(batch))
    out = model.apply(params, x, jnp.zeros((x.shape[0], num_slots, latent)))  # means
    masks = jnp.exp(out["log_masks"])[..., 0]  # [B, K, H, W]
    recon = jnp.sum(masks[..., None] * out["rgb"], axis=1)
    return {"images": x, "masks": masks, "components": out["rgb"], "reconstruction": recon,
            "decoded_masks": jax.nn.softmax(out["mask_logits"], axis=1)[..., 0],
            "segmentation": jnp.argmax(masks, axis=1).astype(jnp.int32)}

  config = dict(num_slots=num_slots, latent=latent, beta=beta, gamma=gamma, sigma_bg=sigma_bg,
                sigma_fg=sigma_fg, unet_channels=unet_channels, enc_filters=list(enc_filters),
                dec_filters=list(dec_filters), learning_rate=learning_rate,
                image_size=image_size)
  full_dim = num_slots * latent
  needs_selection = size != "full"
  return interface.Representation(
      name="monet", size=size, dim=interface.SIZE_DIMS[size] if needs_selection else full_dim,
      full_dim=full_dim, trainable=True, paired=False, image_size=image_size, config=config,
      init_fn=init_fn, encode_fn=encode_fn, loss_fn=loss_fn, outputs_fn=outputs_fn,
      optimizer_fn=lambda: optax.rmsprop(learning_rate),
      dim_names=tuple(f"slot{k}_z{i}" for k in range(num_slots) for i in range(latent)),
      needs_selection=needs_selection)
