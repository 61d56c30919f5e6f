"""representations.evaluation on synthetic squares: the Transporter keypoint summary measures
distances to the projected centres (the bar) and to the centroids of the visible pixels."""

import jax

from repmatters import representations
from repmatters.representations import evaluation, synthetic, train


def test_transporter_keypoints_to_centres_and_mask_centroids():
  rep = representations.make("transporter", "full", image_size=16, filters=(4, 4, 8, 8),
                             refine_filters=8)
  single = synthetic.MovingSquares(16, 8, seed=1)
  pairs = synthetic.MovingSquares(16, 8, pairs=True, seed=2)
  state = train.create_train_state(rep, jax.random.PRNGKey(0), train.device_batch(pairs.sample()))
  result = evaluation.evaluate(rep, state.params, single, pairs, num_frames=32, threshold=2.0)
  kp = result["keypoints"]
  for name in synthetic.OBJECTS:
    for key in (f"{name}_within", f"{name}_centroid_within"):
      assert 0.0 <= kp[key] <= 1.0
    # Squares drawn whole (those on top): centroid and centre coincide, so the two distances
    # differ at most by the shift occlusion causes (under one square width).
    assert abs(kp[f"{name}_centroid_mean_px"] - kp[f"{name}_mean_px"]) < single.square
    # Reference: the visible centroid itself against the centre, at most the occlusion shift.
    assert 0.0 <= kp[f"reference_centroid_{name}_within"] <= 1.0
    assert kp[f"reference_centroid_{name}_mean_px"] < single.square / 2
  assert set(kp) >= {"min_within", "centroid_min_within", "mean_px", "centroid_mean_px",
                     "reference_centroid_min_within"}
  assert "centroid_threshold_px" not in kp
  assert set(evaluation.scalars(result)) >= {"keypoints/green_centroid_within"}
