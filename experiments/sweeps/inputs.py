"""Representations as agent inputs (paper Sec. 4.1, Figure 4 and the appendix input figure).

Per task domain (lift, stack, push): the state (simulator features) and pixel baselines, which
see the full observation in every row, and every representation at Small (2 dims), Medium (16)
and Full size, with the handcrafted auxiliary tasks and the improved SAC-Q scheduler.
"""

from . import REPRESENTATIONS, SIZE_DIMS, TASKS, Budget, Layout, Sweep, make_run

# Default budget: train_agent's own defaults (10M env steps, 256 envs). Not the paper's
# budget (its figures give none we can read); set --budget_env_steps to what fits the device.
BUDGET = Budget(env_steps=10_000_000, num_envs=256)


def make(tasks=TASKS, representations=REPRESENTATIONS, sizes=("small", "medium", "full"),
         scheduler="sacq_improved", budget=BUDGET) -> Sweep:
  runs = []
  for task in tasks:
    for baseline in ("state", "pixels"):
      runs.append(make_run("%s-%s" % (task, baseline),
                           {"task": task, "condition": baseline, "size": None},
                           task=task, inputs=baseline, aux_tasks="handcrafted",
                           scheduler=scheduler))
    for rep in representations:
      for size in sizes:
        runs.append(make_run("%s-%s-%s" % (task, rep, size),
                             {"task": task, "condition": rep, "size": size},
                             representation=rep, size=size, task=task, inputs=rep,
                             representation_size=SIZE_DIMS[size], aux_tasks="handcrafted",
                             scheduler=scheduler))
  layout = Layout(cols="task", col_values=tuple(tasks), rows="size",
                  row_values=tuple(s for s in ("full", "medium", "small") if s in sizes),
                  title="Representations as inputs")
  return Sweep(name="inputs", description=__doc__.strip().splitlines()[0], runs=tuple(runs),
               budget=budget, layout=layout, slice_keys=("task", "size", "condition"))
