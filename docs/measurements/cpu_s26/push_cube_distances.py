"""Per traced env of an evaluate.py --trace_envs CSV: each push cube's horizontal distance to its
MATCH_POSITIONS target at the start, its minimum and at the end, and the TCP's to the green cube.

  python3 docs/measurements/cpu_s26/push_cube_distances.py <trace.csv[.gz]> [<out.json> [<out.png>]]
"""
import collections
import csv
import gzip
import json
import sys

import numpy as np

from repmatters.sim import rewards

targets = rewards.MATCH_TARGETS
rows = collections.defaultdict(list)
opener = gzip.open if sys.argv[1].endswith(".gz") else open
for r in csv.DictReader(opener(sys.argv[1], "rt")):
  rows[int(r["env"])].append({k: float(v) for k, v in r.items()})
out = []
for env, rs in sorted(rows.items()):
  rec = {"env": env, "series": {}}
  for i, cube in enumerate(("green", "yellow")):
    d = [float(np.hypot(r[cube + "_x"] - targets[i][0], r[cube + "_y"] - targets[i][1]))
         for r in rs]
    rec[cube] = {"start": d[0], "min": min(d), "end": d[-1], "on_target_end": d[-1] < 0.02}
    rec["series"][cube] = d
  tg = [np.hypot(r["tcp_x"] - r["green_x"], r["tcp_y"] - r["green_y"]) for r in rs]
  rec["tcp_to_green_min"] = min(tg)
  out.append(rec)
  print("env %d: green %.3f -> min %.3f -> end %.3f m | yellow %.3f -> min %.3f -> end %.3f m | "
        "TCP to green min %.3f m" % (env, rec["green"]["start"], rec["green"]["min"],
                                     rec["green"]["end"], rec["yellow"]["start"],
                                     rec["yellow"]["min"], rec["yellow"]["end"], min(tg)))
if len(sys.argv) > 2:
  json.dump([{k: v for k, v in rec.items() if k != "series"} for rec in out],
            open(sys.argv[2], "w"), indent=1, default=float)
if len(sys.argv) > 3:
  import matplotlib  # pylint: disable=g-import-not-at-top
  matplotlib.use("Agg")
  import matplotlib.pyplot as plt  # pylint: disable=g-import-not-at-top
  fig, axes = plt.subplots(1, 2, figsize=(9, 3.2), sharey=True)
  for ax, cube in zip(axes, ("green", "yellow")):
    for rec in out:
      ax.plot(100 * np.asarray(rec["series"][cube]), lw=1)
    ax.axhline(2.0, color="k", ls="--", lw=0.8)
    ax.set_title("%s cube: distance to its target" % cube)
    ax.set_xlabel("step")
  axes[0].set_ylabel("cm (dashed: 2 cm, rewarded)")
  fig.tight_layout()
  fig.savefig(sys.argv[3], dpi=100)
