"""Per traced env of an evaluate.py --trace_envs CSV: each push cube's horizontal distance to its
MATCH_POSITIONS target at the start, its minimum and at the end, and the TCP's to the green cube.

  python3 docs/measurements/cpu_s26/push_cube_distances.py <trace.csv> [<out.json>]
"""
import collections
import csv
import json
import sys

import numpy as np

from repmatters.sim import rewards

targets = rewards.MATCH_TARGETS
rows = collections.defaultdict(list)
for r in csv.DictReader(open(sys.argv[1])):
  rows[int(r["env"])].append({k: float(v) for k, v in r.items()})
out = []
for env, rs in sorted(rows.items()):
  rec = {"env": env}
  for i, cube in enumerate(("green", "yellow")):
    d = [np.hypot(r[cube + "_x"] - targets[i][0], r[cube + "_y"] - targets[i][1]) for r in rs]
    rec[cube] = {"start": d[0], "min": min(d), "end": d[-1], "on_target_end": d[-1] < 0.02}
  tg = [np.hypot(r["tcp_x"] - r["green_x"], r["tcp_y"] - r["green_y"]) for r in rs]
  rec["tcp_to_green_min"] = min(tg)
  out.append(rec)
  print("env %d: green %.3f -> min %.3f -> end %.3f m | yellow %.3f -> min %.3f -> end %.3f m | "
        "TCP to green min %.3f m" % (env, rec["green"]["start"], rec["green"]["min"],
                                     rec["green"]["end"], rec["yellow"]["start"],
                                     rec["yellow"]["min"], rec["yellow"]["end"], min(tg)))
if len(sys.argv) > 2:
  json.dump(out, open(sys.argv[2], "w"), indent=1, default=float)
