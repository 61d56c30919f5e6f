# The visible pixels centroid of each cube against its projected centre, per camera and render
# size (distances in 64-px units): python3 visible_centroid_by_camera.py <dataset_dir>.
import os, sys, json
os.environ.setdefault("XLA_FLAGS", "--xla_cpu_use_fusion_emitters=false")
import numpy as np
from repmatters.data import reader, states
from repmatters.representations import metrics
from repmatters.sim import scene
ds = reader.Dataset(sys.argv[1])
out = {}
for cam in scene.CAMERA_NAMES:
  for size in (64, 128):
    src = reader.FrameSource(ds, batch_size=128, cameras=(cam,), image_size=size, seed=0, split=sys.argv[2] if len(sys.argv) > 2 else "train")
    labels = [states.SEGMENT_NAMES.index(c) for c in states.CUBES]
    d, v = [], []
    for _ in range(4):
      b = next(src)
      c, seen = metrics.mask_centroids(np.asarray(b["segmentation"]), labels)
      d.append(np.linalg.norm((c - np.asarray(b["object_centres"])) * 64.0 / size, axis=-1)); v.append(seen)
    s = metrics.keypoint_summary(np.concatenate(d), np.concatenate(v), 2.0, list(states.CUBES))
    out["%s_%d" % (cam, size)] = s
    print(cam, size, {k: (round(x, 3) if isinstance(x, float) else x) for k, x in s.items()}, flush=True)
json.dump(out, open("visible_centroid_vs_projected_centre_by_camera.json", "w"), indent=1)
