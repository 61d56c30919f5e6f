"""Coverage summary of a dataset: what the states cover, as a PNG and a dict of counts.

  stats = coverage.summarise(dataset_dir, png_path)

Rows 1-3: histograms of the green, yellow and blue cube's x, y, z (z on a log count scale, with
the "lifted" threshold rest + 3 cm marked). Row 4: the gripper opening, the number of steps with
each cube lifted, and the episodes per behaviour mode.
"""

from typing import Any, Dict

from matplotlib.figure import Figure
import numpy as np

from repmatters.data import reader
from repmatters.data import states
from repmatters.sim import scene

_COLOURS = {"green": "tab:green", "yellow": "gold", "blue": "tab:blue"}


def stats(ds: reader.Dataset) -> Dict[str, Any]:
  """Counts over the valid steps of a loaded Dataset."""
  idx = ds.valid_steps(np.arange(ds.num_episodes))
  cube_pos = ds.steps["cube_pos"][idx]                                  # [S, 3, 3]
  lifted = states.lifted(cube_pos)                                      # [S, 3]
  rew = ds.steps["rewards"][idx] if "rewards" in ds.steps else None
  modes = ds.manifest["mode_names"]
  out = {
      "episodes": int(ds.num_episodes), "steps": int(len(idx)),
      "lifted_steps": {c: int(lifted[:, i].sum()) for i, c in enumerate(states.CUBES)},
      "any_lifted_steps": int(lifted.any(1).sum()),
      "episodes_per_mode": {m: int(np.sum(ds.episodes["ep_mode"] == i)) for i, m in
                            enumerate(modes)},
      "gripper_opening_mean": float(ds.steps["gripper"][idx].mean()),
  }
  if rew is not None:
    names = list(ds.reward_names)
    out["grasp_steps"] = int(np.sum(rew[:, names.index("grasp")] > 0.5))
    out["stack_steps"] = int(np.sum(rew[:, names.index("stack")] > 0.5))
    grasped = rew[:, names.index("grasp")] > 0.5
    out["episodes_with_grasp"] = int(len(np.unique(ds.steps["episode"][idx][grasped])))
  return out


def summarise(dataset_dir: str, png_path: str, verify: bool = True) -> Dict[str, Any]:
  """Writes the coverage PNG of `dataset_dir` to `png_path`; returns `stats`."""
  ds = reader.Dataset(dataset_dir, fields=("cube_pos", "gripper", "rewards"), verify=verify)
  s = stats(ds)
  idx = ds.valid_steps(np.arange(ds.num_episodes))
  pos = ds.steps["cube_pos"][idx]
  rest = float(ds.manifest["model"]["cube_rest_z"])
  fig = Figure(figsize=(12, 13))
  axes = fig.subplots(4, 3)
  centre = np.asarray(scene.BASKET_CENTER, np.float64)
  ranges = [(centre[0] - 0.13, centre[0] + 0.13), (centre[1] - 0.13, centre[1] + 0.13),
            (rest - 0.01, rest + 0.25)]                               # values outside: edge bins
  for i, cube in enumerate(states.CUBES):
    for j, axis in enumerate("xyz"):
      ax = axes[i, j]
      ax.hist(np.clip(pos[:, i, j], *ranges[j]), bins=60, range=ranges[j],
              color=_COLOURS[cube])
      ax.set_title("%s cube %s (m)" % (cube, axis))
      if axis == "z":
        ax.set_yscale("log")
        ax.axvline(rest + states.LIFT_HEIGHT, color="k", ls="--", lw=1, label="lifted")
        ax.legend(loc="upper right")
  ax = axes[3, 0]
  ax.hist(np.clip(ds.steps["gripper"][idx] * 1000.0, 0.0, 86.0), bins=43, range=(0.0, 86.0),
          color="0.4")
  ax.set_title("gripper opening (mm)")
  ax = axes[3, 1]
  counts = [s["lifted_steps"][c] for c in states.CUBES]
  bars = ax.bar(states.CUBES, counts, color=[_COLOURS[c] for c in states.CUBES])
  for b, n in zip(bars, counts):
    ax.text(b.get_x() + b.get_width() / 2, b.get_height(), "%d\n(%.1f%%)"
            % (n, 100.0 * n / max(s["steps"], 1)), ha="center", va="bottom", fontsize=8)
  ax.set_title("steps with the cube lifted (z > rest + 3 cm)")
  ax.set_ylim(0, max(max(counts), 1) * 1.3)
  ax = axes[3, 2]
  modes = list(s["episodes_per_mode"])
  ax.bar(modes, [s["episodes_per_mode"][m] for m in modes], color="0.5")
  ax.set_title("episodes per behaviour")
  fig.suptitle("%s: %d episodes, %d steps; grasp on %d steps"
               % (dataset_dir, s["episodes"], s["steps"], s.get("grasp_steps", -1)))
  fig.tight_layout()
  fig.savefig(png_path, dpi=80)
  return s
