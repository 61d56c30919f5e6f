"""A few training steps reduce the Transporter loss."""

from repmatters import representations
from tests.representations import train_utils


def test_transporter_loss_decreases():
  rep = representations.make("transporter", "full", image_size=32)
  before, after = train_utils.loss_before_after(rep, 10, train_utils.fixed_batch(rep))
  assert after < 0.8 * before, (before, after)
