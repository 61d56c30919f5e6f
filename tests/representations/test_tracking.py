"""After a short run on the moving squares, Transporter keypoints sit on the squares."""

import jax
import numpy as np

from repmatters import representations
from repmatters.representations import metrics
from repmatters.representations import synthetic
from repmatters.representations import train
from repmatters.representations import transporter

SIZE = 32


def within_2px(rep, params):
  """Per square: fraction of held-out frames with a keypoint within 2 px of its centre."""
  b = synthetic.MovingSquares(SIZE, 256, seed=5).sample()
  kp = transporter.keypoints_to_pixels(rep.encode_full(params, b["images"]), SIZE,
                                       rep.config["feature_size"])
  d = metrics.keypoint_distances(np.asarray(kp), b["object_centres"])
  s = metrics.keypoint_summary(d, b["object_visible"], 2.0, synthetic.OBJECTS)
  return np.array([s[f"{o}_within"] for o in synthetic.OBJECTS])


def test_transporter_keypoints_track_squares():
  # Narrow encoders (16, 16, 32, 32) to fit a CPU test; otherwise the paper's model.
  rep = representations.make("transporter", "full", image_size=SIZE, learning_rate=2e-3,
                             filters=(16, 16, 32, 32), refine_filters=32)
  src = synthetic.MovingSquares(SIZE, 8, pairs=True, seed=0)
  state = train.create_train_state(rep, jax.random.PRNGKey(0), src.sample())
  before = within_2px(rep, state.params)
  step = train.make_train_step(rep)
  for _ in range(600):
    state, _ = step(state, train.device_batch(next(src)))
  after = within_2px(rep, state.params)
  assert before.max() < 0.5, before
  # Measured: green 1.0, blue 0.98 (yellow, low contrast to the floor, comes later).
  assert np.sum(after >= 0.9) >= 2, after
