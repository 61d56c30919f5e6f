"""Push's reset layout (`push_layout="unsolved"`): each cube's distance to its own MATCH target
over many resets, from the env's own sampler and config.

  XLA_FLAGS=--xla_cpu_use_fusion_emitters=false python3 \
    docs/measurements/cpu_s41/push_layout_own_target_distances.py [<out.json>]
"""
import json
import sys

import jax
import numpy as np

from repmatters.sim import layout, rewards, scene
from repmatters.sim.env import default_config

NUM_RESETS = 4096
c = default_config()
targets = np.asarray(rewards.MATCH_TARGETS[:, :2])
out = {"resets": NUM_RESETS, "own_clearance": c.push_own_clearance, "spread": c.cube_spread}
for name, sampler in (("unsolved", layout.sample_cube_layout),
                      ("balanced", layout.sample_balanced_layout)):   # push_layout=<name>
  sample = jax.jit(jax.vmap(lambda k: sampler(
      k, center=np.asarray(scene.BASKET_CENTER[:2]), targets=targets, spread=c.cube_spread,
      min_distance=c.cube_min_distance, own_clearance=c.push_own_clearance,
      attempts=32, candidates=256)))                    # as SawyerBasketEnv._sample_cubes
  xy = np.asarray(sample(jax.random.split(jax.random.PRNGKey(0), NUM_RESETS)))  # [N, 3, 2]
  for i, cube in enumerate(("green", "yellow")):
    d = np.linalg.norm(xy[:, i] - targets[i], axis=-1)
    r = {"median": float(np.median(d)), "q10": float(np.quantile(d, 0.1)),
         "q90": float(np.quantile(d, 0.9)), "mean": float(d.mean()),
         "over_6cm": float(np.mean(d > 0.06))}
    # (the unsolved rows keep their session-41 keys: "green", "yellow")
    out[cube if name == "unsolved" else name + "/" + cube] = r
    print("%-8s %-6s own-target distance: median %.3f m, q10 %.3f, q90 %.3f, over 6 cm %.1f%%"
          % (name, cube, r["median"], r["q10"], r["q90"], 100 * r["over_6cm"]))
if len(sys.argv) > 1:
  json.dump(out, open(sys.argv[1], "w"), indent=1)
