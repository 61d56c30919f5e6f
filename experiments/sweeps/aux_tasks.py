"""Representations as auxiliary tasks (paper Sec. 4.2, Figure 5).

State (feature) inputs in every run. Per task domain: the feature-control tasks (min / max of
each embedding dimension, plus the sparse final task) of every representation at Small (2 dims:
4 tasks) and Medium (16 dims: 32 tasks), against the handcrafted curriculum and the sparse final
task alone ('none', the figure's no-auxiliary-task baseline).
"""

from . import REPRESENTATIONS, SIZE_DIMS, TASKS, Budget, Layout, Sweep, make_run

# Default budget: train_agent's own defaults (10M env steps, 256 envs), not the paper's.
BUDGET = Budget(env_steps=10_000_000, num_envs=256)
# train_agent --aux_tasks value for "main task only" (the sparse final task alone).
NO_AUX_TASKS = "none"


def make(tasks=TASKS, representations=REPRESENTATIONS, sizes=("small", "medium"),
         scheduler="sacq_improved", budget=BUDGET) -> Sweep:
  runs = []
  for task in tasks:
    for baseline in ("handcrafted", NO_AUX_TASKS):
      runs.append(make_run("%s-%s" % (task, baseline),
                           {"task": task, "condition": baseline, "size": None},
                           task=task, inputs="state", aux_tasks=baseline, scheduler=scheduler))
    for rep in representations:
      for size in sizes:
        runs.append(make_run("%s-%s-%s" % (task, rep, size),
                             {"task": task, "condition": rep, "size": size},
                             representation=rep, size=size, task=task, inputs="state",
                             aux_tasks=rep, representation_size=SIZE_DIMS[size],
                             scheduler=scheduler))
  layout = Layout(cols="size", col_values=tuple(s for s in ("medium", "small") if s in sizes),
                  rows="task", row_values=tuple(tasks), title="Representations as auxiliary tasks")
  return Sweep(name="aux_tasks", description=__doc__.strip().splitlines()[0], runs=tuple(runs),
               budget=budget, layout=layout, slice_keys=("task", "size", "condition"))
