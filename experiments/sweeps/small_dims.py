"""Which two dims make a Small input: the Small selection (green x, y) against green y, z.

Not a study of the paper: a test of why MONet and Transporter fail `inputs:lift:small` (BUILD_NOTES,
"Why MONet and Transporter may fail at Small"). `metrics.select_dimensions` gives Small the most
important dim for the green cube's x and the one for its y, so neither carries the cube's
height, which lifting is about. Here each of those models also runs with the most important dim
for green y and the one for green z (--representation_dims). The state, colour segmentation and
Small runs are the inputs sweep's own (the same train_agent flags, so `run_sweep` copies them
from there when they are done, and trains them once either way).
"""

from . import Layout, Sweep, make_run
from . import inputs

# Most important full-code dim for green y, then for green z, by the gradient-boosted-tree
# importances of the models in docs/representations (docs/measurements/2026-12-21_h100_s35/
# rep_*/selection.json, read in session 51): MONet slot5_z0 (0.700 of green y's importance)
# and 56 (0.622 of green z's); Transporter kp9_y (19: 0.363) and 13 (0.428). Both pairs lie in
# the models' Medium selections, so their dataset ranges are Medium's.
GREEN_YZ_DIMS = {"monet": (80, 56), "transporter": (19, 13)}
SMALL_YZ = "small_yz"   # size tag of the green y, z runs


def make(task="lift", budget=inputs.BUDGET) -> Sweep:
  base = inputs.make(tasks=(task,), representations=("monet", "transporter",
                                                      "colour_segmentation"),
                     sizes=("small",), budget=budget)
  runs = [r for r in base.runs if r.tag["condition"] != "pixels"]
  for rep, dims in GREEN_YZ_DIMS.items():
    runs.append(make_run("%s-%s-%s" % (task, rep, SMALL_YZ),
                         {"task": task, "condition": rep, "size": SMALL_YZ},
                         representation=rep, task=task, inputs=rep,
                         representation_dims=",".join(map(str, dims)), aux_tasks="handcrafted",
                         scheduler="sacq_improved"))
  layout = Layout(cols="task", col_values=(task,), rows="size", row_values=("small", SMALL_YZ),
                  title="Small inputs: green x, y against green y, z")
  return Sweep(name="small_dims", description=__doc__.strip().splitlines()[0], runs=tuple(runs),
               budget=budget, layout=layout, slice_keys=("task", "size", "condition"))
