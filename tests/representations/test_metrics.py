"""Metrics against small cases with known answers."""

import itertools

import numpy as np
import pytest

from repmatters.representations import metrics as M


def brute_force_ari(a, b):
  """ARI from pair counting over all point pairs (Hubert & Arabie)."""
  pairs = list(itertools.combinations(range(len(a)), 2))
  same_a = np.array([a[i] == a[j] for i, j in pairs])
  same_b = np.array([b[i] == b[j] for i, j in pairs])
  n11 = np.sum(same_a & same_b)
  n = len(pairs)
  expected = same_a.sum() * same_b.sum() / n
  return (n11 - expected) / (0.5 * (same_a.sum() + same_b.sum()) - expected)


def test_ari_known_cases():
  rs = np.random.RandomState(0)
  a = rs.randint(0, 4, 3000)
  assert M.adjusted_rand_index(a, a) == pytest.approx(1.0)
  assert M.adjusted_rand_index(a, (a + 1) % 4 + 10) == pytest.approx(1.0)  # relabelled
  assert abs(M.adjusted_rand_index(a, rs.randint(0, 4, 3000))) < 0.01
  # A hand-sized case: [0,0,0,1,1,1] vs [0,0,1,1,2,2] has ARI 0.24242...
  assert M.adjusted_rand_index([0, 0, 0, 1, 1, 1], [0, 0, 1, 1, 2, 2]) == pytest.approx(8 / 33)
  for _ in range(5):
    x, y = rs.randint(0, 3, 12), rs.randint(0, 4, 12)
    assert M.adjusted_rand_index(x, y) == pytest.approx(brute_force_ari(x, y))
  assert M.adjusted_rand_index([1, 1, 1], [2, 2, 2]) == 1.0


def test_foreground_ari_ignores_background():
  true = np.zeros((2, 6, 6), np.int32)
  true[0, :2, :2] = 1
  true[0, 3:, 3:] = 2
  pred = true.copy() + 5
  pred[0][true[0] == 0] = 7  # background pixels merged with object 2's slot: ignored
  pred[0, :2, :2] = 7
  out = M.foreground_ari(true, pred)
  assert np.isnan(out[1])  # no foreground at all
  # object 1 and object 2 both predicted 7 -> one cluster over all fg pixels: ARI 0.
  assert out[0] == pytest.approx(0.0)
  pred2 = np.where(true == 0, 3, true)  # perfect on fg, anything on bg
  pred2[0, 0, 5] = 1
  assert M.foreground_ari(true, pred2)[0] == pytest.approx(1.0)


def test_mig_known_cases():
  rs = np.random.RandomState(1)
  f = rs.rand(5000, 3)
  perfect = M.mig(np.c_[f[:, 2] * 3 - 1, f[:, 0], f[:, 1] * 0.5], f)
  assert perfect["mig"] > 0.97
  assert M.mig(rs.rand(5000, 5), f)["mig"] < 0.02
  # Two exact copies of factor 0: no gap for it; factors 1, 2 perfect -> MIG = 2/3.
  dup = M.mig(np.c_[f[:, 0], f[:, 0], f[:, 1], f[:, 2]], f)
  assert dup["mig_per_factor"][0] == pytest.approx(0.0, abs=1e-9)
  assert dup["mig"] == pytest.approx(2 / 3, abs=0.02)
  # Discrete factors are used as classes; MI of a code equal to a binary factor = its entropy.
  b = rs.randint(0, 2, (4000, 1))
  out = M.mig(np.c_[b[:, 0].astype(float), rs.rand(4000)], b)
  assert out["factor_entropy"][0] == pytest.approx(np.log(2), abs=0.01)
  assert out["mig"] > 0.95
  # Constant factor: ignored.
  assert np.isnan(M.mig(f, np.c_[f[:, :1], np.zeros(5000)])["mig_per_factor"][1])


def test_dci_from_importance_known_cases():
  eye = M.dci_from_importance(np.eye(4))
  assert eye["disentanglement"] == pytest.approx(1.0, abs=1e-6)
  assert eye["completeness"] == pytest.approx(1.0, abs=1e-6)
  flat = M.dci_from_importance(np.ones((4, 4)))
  assert flat["disentanglement"] == pytest.approx(0.0, abs=1e-6)
  assert flat["completeness"] == pytest.approx(0.0, abs=1e-6)
  # One code explains both factors: completeness 1, disentanglement 0.
  one = M.dci_from_importance(np.array([[1.0, 1.0], [0.0, 0.0]]))
  assert one["disentanglement"] == pytest.approx(0.0, abs=1e-6)
  assert one["completeness"] == pytest.approx(1.0, abs=1e-6)


def test_gradient_boosted_trees_fit_a_step_and_rank_features():
  rs = np.random.RandomState(2)
  x = rs.rand(2000, 3)
  y = np.where(x[:, 1] > 0.6, 2.0, -1.0) + 0.5 * x[:, 2]
  model = M.GradientBoostedTrees(num_trees=60).fit(x, y)
  pred = model.predict(x)
  assert np.mean((pred - y) ** 2) < 0.05 * np.var(y)
  # Misfits only in the one of 32 quantile bins that straddles the step.
  bad = np.abs(pred - y) > 0.5
  assert bad.mean() < 1 / 32 + 0.01 and np.all(np.abs(x[bad, 1] - 0.6) < 0.05)
  imp = model.importance_ / model.importance_.sum()
  assert imp[1] > 0.85 and imp[0] < 0.02 and imp[2] > imp[0]


def test_dci_known_cases():
  rs = np.random.RandomState(3)
  f = rs.rand(3000, 3)
  good = M.dci(np.c_[f[:, [2, 0, 1]], rs.rand(3000)], f, num_trees=50)
  assert good["disentanglement"] > 0.9 and good["completeness"] > 0.9
  assert good["informativeness"] > 0.95
  np.testing.assert_array_equal(np.argmax(good["importance"], axis=0), [1, 2, 0])
  mixed = M.dci(f @ rs.randn(3, 3), f, num_trees=50)
  assert mixed["disentanglement"] < good["disentanglement"] - 0.3
  rand = M.dci(rs.rand(3000, 3), f, num_trees=50)
  assert rand["informativeness"] < 0.05


def test_dci_informativeness_rare_factor_is_bounded():
  # A factor that varies only on a few frames: the held-out split can hold none of them, and
  # R^2 over that split's own (near-zero) variance would be hugely negative.
  rs = np.random.RandomState(4)
  codes = rs.rand(256, 4)
  rare = 1e-6 * rs.rand(256)
  rare[:3] = 1.0
  f = np.c_[codes[:, 0], rare, np.zeros(256)]  # a learnable, a rare and a constant factor
  out = M.dci(codes, f, num_trees=30)
  per = out["informativeness_per_factor"]
  assert per[0] > 0.9
  assert -0.2 < per[1] <= 1.0  # ~0 / 256 of variance missed on the held-out frames
  # The constant factor gets no regressor and stays out of the mean.
  assert out["informativeness"] == pytest.approx(np.mean(per[:2]))


def test_keypoint_distances():
  kp = np.array([[[1.0, 1.0], [10.0, 10.0], [4.0, 5.0]]])
  centres = np.array([[[1.0, 2.0], [7.0, 9.0]]])
  d = M.keypoint_distances(kp, centres)
  np.testing.assert_allclose(d, [[1.0, np.sqrt(10.0)]])
  s = M.keypoint_summary(np.array([[1.0, 3.0], [2.5, 1.5]]), np.array([[True, True], [True, False]]),
                         threshold=2.0, names=["green", "yellow"])
  assert s["green_within"] == 0.5 and s["yellow_within"] == 0.0
  assert s["green_mean_px"] == pytest.approx(1.75) and s["yellow_mean_px"] == 3.0
  assert s["min_within"] == 0.0


def test_mask_centroids():
  seg = np.zeros((2, 4, 6), np.int32)
  seg[0, 1:3, 2:4] = 1  # a 2 x 2 block: rows 1-2, cols 2-3 -> centre (3.0, 2.0)
  seg[0, 0, 5] = 2      # one pixel: row 0, col 5 -> (5.5, 0.5)
  seg[1, 3, 0:2] = 1    # rows 3, cols 0-1 -> (1.0, 3.5); label 2 absent
  centres, visible = M.mask_centroids(seg, [1, 2])
  np.testing.assert_allclose(centres[0], [[3.0, 2.0], [5.5, 0.5]])
  np.testing.assert_allclose(centres[1, 0], [1.0, 3.5])
  assert np.all(np.isnan(centres[1, 1]))
  np.testing.assert_array_equal(visible, [[True, True], [True, False]])


def test_select_dimensions_prefers_green_then_yellow():
  names = ["blue_x", "green_x", "green_y", "yellow_x", "yellow_y"]
  imp = np.zeros((6, 5))
  imp[0, 0] = 1.0  # blue_x
  imp[3, 1] = 0.9  # green_x
  imp[5, 2] = 0.8  # green_y
  imp[1, 3] = 0.7  # yellow_x
  imp[2, 4] = 0.6  # yellow_y
  imp[4, 1] = 0.1  # a weaker green_x code
  assert M.select_dimensions(imp, names, 2) == (3, 5)
  assert M.select_dimensions(imp, names, 5) == (3, 5, 1, 2, 4)
  assert M.priority_factors(names) == [1, 2, 3, 4]
  with pytest.raises(ValueError):
    M.select_dimensions(imp, names, 7)
  # With position factors named <cube>_<axis>, orientations and other cubes are skipped.
  data_names = ["green_x", "green_y", "green_z", "yellow_x", "yellow_y", "yellow_z",
                "green_qw", "blue_x", "tcp_x"]
  assert M.priority_factors(data_names) == [0, 1, 2, 3, 4, 5]
  assert M.priority_factors(["a_green_thing", "b", "yellowness"]) == [0, 2]
