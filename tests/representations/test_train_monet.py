"""A few training steps reduce the MONet loss."""

from repmatters import representations
from tests.representations import train_utils


def test_monet_loss_decreases():
  assert representations.make("monet").config["beta"] == 5.0
  assert representations.make("monet").config["sigma_fg"] == 0.12
  rep = representations.make("monet", "full", image_size=32, learning_rate=1e-3, unet_channels=16,
                             enc_filters=(16, 16, 16, 16), dec_filters=(16, 16, 16, 16))
  before, after = train_utils.loss_before_after(rep, 8, train_utils.fixed_batch(rep, batch_size=2))
  assert after < 0.95 * before, (before, after)
