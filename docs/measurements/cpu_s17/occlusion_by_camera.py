# Why a cube's visible-pixel centroid misses its projected centre (the Transporter 2-px bar):
# projection error or occlusion? Per camera, on 256 frames of a dataset: each cube's projected
# silhouette (the hull of its 8 projected corners), the fraction of it that shows (mask area /
# hull area), the mask centroid's and the hull centroid's distance to the projected centre, and
# for cubes less than 70% visible what covers most of the hidden part.
# python3 occlusion_by_camera.py <dataset_dir> [size] [out.json]   (distances in 64-px units)
import json
import os
import sys
os.environ.setdefault("XLA_FLAGS", "--xla_cpu_use_fusion_emitters=false")
import jax
import jax.numpy as jnp
from matplotlib.path import Path
import numpy as np
from repmatters.data import reader, states
from repmatters.representations import metrics
from repmatters.sim import scene

SIGNS = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], np.float32)


def hull(p):
  """Convex hull (monotone chain) of points [N, 2], counter-clockwise."""
  p = sorted(map(tuple, p))
  def chain(pts):
    h = []
    for q in pts:
      while len(h) >= 2 and ((h[-1][0] - h[-2][0]) * (q[1] - h[-2][1])
                             - (h[-1][1] - h[-2][1]) * (q[0] - h[-2][0])) <= 0:
        h.pop()
      h.append(q)
    return h
  return np.array(chain(p)[:-1] + chain(p[::-1])[:-1])


def area_centroid(h):
  x, y = h[:, 0], h[:, 1]
  x1, y1 = np.roll(x, -1), np.roll(y, -1)
  c = x * y1 - x1 * y
  a = c.sum() / 2
  return abs(a), np.array([((x + x1) * c).sum(), ((y + y1) * c).sum()]) / (6 * a)


def main(directory, size=64, out=None):
  ds = reader.Dataset(directory)
  idx = np.random.default_rng(0).choice(ds.valid_steps(ds.split_rows("train")), 256, replace=False)
  jj, ii = np.meshgrid(np.arange(size) + 0.5, np.arange(size) + 0.5)
  pixels = np.stack([jj.ravel(), ii.ravel()], -1)
  result = {"frames": len(idx), "size": size, "dataset": os.path.abspath(directory)}
  for cam in scene.CAMERA_NAMES:
    view = states.SceneView((cam,), size, size)
    def one(qpos):
      d = view.kinematics(qpos)
      fr = view.frame(qpos, jnp.int32(0))
      rot = d.xmat[view.ids.cube_body].reshape(3, 3, 3)
      corners = (d.xpos[view.ids.cube_body][:, None]
                 + scene.CUBE_HALF * jnp.einsum("cij,kj->cki", rot, SIGNS))   # [3, 8, 3]
      return (fr["segmentation"], fr["object_centres"],
              jax.vmap(lambda c: view.project(d, c, jnp.int32(0)))(corners))  # [3, 8, 2]
    seg, centre, corners = map(np.asarray, jax.jit(jax.vmap(one))(jnp.asarray(ds.steps["qpos"][idx])))
    labels = [states.SEGMENT_NAMES.index(name) for name in states.CUBES]
    mask_c, seen = metrics.mask_centroids(seg, labels)                         # [B, 3, 2], [B, 3]
    rows, cover = [], {}
    for b in range(len(idx)):
      for k, label in enumerate(labels):
        if not seen[b, k]:
          continue
        mask = seg[b] == label
        h = hull(corners[b, k])
        area, hull_c = area_centroid(h)
        shown = mask.sum() / area
        rows.append((shown, np.linalg.norm(mask_c[b, k] - centre[b, k]),
                     np.linalg.norm(hull_c - centre[b, k])))
        if shown < 0.7:
          inside = Path(h).contains_points(pixels).reshape(size, size)
          hidden = seg[b][inside & ~mask]
          if area - inside.sum() > 0.3 * area:
            what = "out of frame"
          elif len(hidden):
            what = states.SEGMENT_NAMES[np.bincount(hidden, minlength=len(states.SEGMENT_NAMES)).argmax()]
          else:
            what = "none"
          cover[what] = cover.get(what, 0) + 1
    r = np.array(rows)
    r[:, 1:] *= 64.0 / size
    bins = {}
    for lo, hi in ((0.9, np.inf), (0.7, 0.9), (0.0, 0.7)):
      s = r[(r[:, 0] >= lo) & (r[:, 0] < hi)]
      bins["shown %.1f-%.1f" % (lo, min(hi, 9))] = {
          "cube_frames": len(s), "mask_centroid_to_centre_px": round(float(s[:, 1].mean()), 3),
          "mask_centroid_within_2px": round(float((s[:, 1] <= 2).mean()), 3),
          "hull_centroid_to_centre_px": round(float(s[:, 2].mean()), 3)}
    result[cam] = {"by_fraction_shown": bins, "mostly_hidden_by": cover,
                   "mask_centroid_within_2px_all": round(float((r[:, 1] <= 2).mean()), 3)}
    print(cam, json.dumps(result[cam]), flush=True)
  if out:
    with open(out, "w") as f:
      json.dump(result, f, indent=1)


if __name__ == "__main__":
  main(sys.argv[1], int(sys.argv[2]) if len(sys.argv) > 2 else 64,
       sys.argv[3] if len(sys.argv) > 3 else None)
