"""beta-VAE (Higgins et al. 2017) as in the paper's appendix "VAE and beta-VAE".

Encoder: 4 conv layers 32x4x4 stride 2, FC 128, Gaussian posterior of `latent`
dims. Decoder: the reverse (FC 128, FC to the last conv map, 4 transposed convs
32x4x4 stride 2, the last one to 3 channels) parametrising a Bernoulli per pixel
channel. ReLU throughout. Adam 1e-4, batch 16. The embedding is the posterior mean.

Betas (our choice; the paper only says "low" and "high"): entangled beta = 1
(a plain VAE), disentangled beta = 8. With a per-pixel Bernoulli likelihood
summed over 128x128x3 values, beta = 8 still leaves a 5 cm cube (~100 pixels at
128 px) worth far more reconstruction nats than the KL cost of encoding its
position, so all cubes are kept while the latents are pushed towards
independence. Both are overridable (`beta=`).
"""

from typing import Sequence, Tuple

import flax.linen as nn
import jax
import jax.numpy as jnp
import optax

from repmatters.representations import interface

BETA_ENTANGLED = 1.0
BETA_DISENTANGLED = 8.0
LATENTS = {"small": 2, "medium": 16, "full": 32}


class Encoder(nn.Module):
  """Image -> posterior mean and log-variance."""
  latent: int
  filters: Sequence[int] = (32, 32, 32, 32)
  hidden: int = 128

  @nn.compact
  def __call__(self, x):  # x: f32[B, H, W, 3] in [0, 1]
    for f in self.filters:
      x = nn.relu(nn.Conv(f, (4, 4), strides=(2, 2), padding="SAME")(x))
    x = x.reshape(x.shape[0], -1)  # [B, H/16 * W/16 * 32]
    x = nn.relu(nn.Dense(self.hidden)(x))
    mean = nn.Dense(self.latent, name="mean")(x)  # [B, L]
    log_var = nn.Dense(self.latent, name="log_var")(x)  # [B, L]
    return mean, log_var


class Decoder(nn.Module):
  """Latent -> Bernoulli logits of the image."""
  image_shape: Tuple[int, int, int]
  filters: Sequence[int] = (32, 32, 32, 32)
  hidden: int = 128

  @nn.compact
  def __call__(self, z):  # z: f32[B, L]
    h, w, c = self.image_shape
    n = len(self.filters)
    h0, w0 = h // 2 ** n, w // 2 ** n
    x = nn.relu(nn.Dense(self.hidden)(z))
    x = nn.relu(nn.Dense(h0 * w0 * self.filters[-1])(x))
    x = x.reshape(z.shape[0], h0, w0, self.filters[-1])  # [B, H/16, W/16, 32]
    for f in reversed(self.filters[:-1]):
      x = nn.relu(nn.ConvTranspose(f, (4, 4), strides=(2, 2), padding="SAME")(x))
    return nn.ConvTranspose(c, (4, 4), strides=(2, 2), padding="SAME")(x)  # [B, H, W, 3]


class BetaVAE(nn.Module):
  latent: int
  image_shape: Tuple[int, int, int]
  filters: Sequence[int] = (32, 32, 32, 32)
  hidden: int = 128

  def setup(self):
    self.encoder = Encoder(self.latent, self.filters, self.hidden)
    self.decoder = Decoder(self.image_shape, self.filters, self.hidden)

  def __call__(self, x, eps):
    mean, log_var = self.encoder(x)
    z = mean + jnp.exp(0.5 * log_var) * eps
    return mean, log_var, self.decoder(z)

  def encode(self, x):
    return self.encoder(x)

  def decode(self, z):
    return self.decoder(z)


def gaussian_kl(mean, log_var):
  """KL(N(mean, exp(log_var)) || N(0, 1)) summed over the last axis."""
  return 0.5 * jnp.sum(jnp.exp(log_var) + mean ** 2 - 1.0 - log_var, axis=-1)


def make(size: str = "full", entangled: bool = True, image_size: int = 128,
         beta=None, latent=None, filters=(32, 32, 32, 32), hidden: int = 128,
         learning_rate: float = 1e-4) -> interface.Representation:
  """A beta-VAE; entangled: a model per size; disentangled: one 32-d model + selection."""
  interface.check_size(size)
  if beta is None:
    beta = BETA_ENTANGLED if entangled else BETA_DISENTANGLED
  if latent is None:
    latent = LATENTS[size] if entangled else LATENTS["full"]
  image_shape = (image_size, image_size, 3)
  model = BetaVAE(latent, image_shape, tuple(filters), hidden)
  beta = float(beta)

  def init_fn(rng, images):
    x = interface.to_float(images)
    return model.init(rng, x, jnp.zeros((x.shape[0], latent)))

  def encode_fn(params, images):
    mean, _ = model.apply(params, interface.to_float(images), method=BetaVAE.encode)
    return mean

  def forward(params, batch, rng):
    x = interface.to_float(interface.batch_images(batch))
    eps = jax.random.normal(rng, (x.shape[0], latent))
    mean, log_var, logits = model.apply(params, x, eps)
    return x, mean, log_var, logits

  def loss_fn(params, batch, rng):
    x, mean, log_var, logits = forward(params, batch, rng)
    recon = jnp.sum(optax.sigmoid_binary_cross_entropy(logits, x), axis=(1, 2, 3))  # [B]
    kl = gaussian_kl(mean, log_var)  # [B]
    loss = jnp.mean(recon + beta * kl)
    mse = jnp.mean((jax.nn.sigmoid(logits) - x) ** 2)
    return loss, {"recon_nll": jnp.mean(recon), "kl": jnp.mean(kl), "mse": mse}

  def outputs_fn(params, batch, rng):
    x = interface.to_float(interface.batch_images(batch))
    mean, _ = model.apply(params, x, method=BetaVAE.encode)
    logits = model.apply(params, mean, method=BetaVAE.decode)
    return {"images": x, "reconstruction": jax.nn.sigmoid(logits), "z": mean}

  name = "beta_vae_entangled" if entangled else "beta_vae_disentangled"
  config = dict(beta=beta, latent=latent, filters=list(filters), hidden=hidden,
                learning_rate=learning_rate, image_size=image_size)
  needs_selection = (not entangled) and size != "full"
  dim = interface.SIZE_DIMS[size] if needs_selection else latent
  return interface.Representation(
      name=name, size=size, dim=dim, full_dim=latent, trainable=True, paired=False,
      image_size=image_size, config=config, init_fn=init_fn, encode_fn=encode_fn,
      loss_fn=loss_fn, outputs_fn=outputs_fn,
      optimizer_fn=lambda: optax.adam(learning_rate),
      dim_names=tuple(f"z{i}" for i in range(latent)),
      needs_selection=needs_selection)
