"""Scheduling ablation on bigger task sets (paper Sec. 4.2.1 and the scheduling figures).

State inputs; 4, 8, 16 or 32 feature-control tasks generated from one representation (2, 4, 8,
16 embedding dims: a min and a max task each) plus the sparse main task; random (uniform)
scheduling against the improved SAC-Q scheduler. The paper names neither the domain nor the
representation of this figure: lift and MONet are our defaults (arguments of `make`).
"""

from . import Budget, Layout, Sweep, make_run

BUDGET = Budget(env_steps=10_000_000, num_envs=256)  # train_agent's defaults, not the paper's
NUM_TASKS = (4, 8, 16, 32)
SCHEDULERS = ("uniform", "sacq_improved")


def make(task="lift", representation="monet", num_tasks=NUM_TASKS, schedulers=SCHEDULERS,
         budget=BUDGET) -> Sweep:
  runs = []
  for n in num_tasks:
    if n % 2:
      raise ValueError("generated tasks come in min / max pairs: %d is odd" % n)
    for scheduler in schedulers:
      # size: which per-size checkpoint a per-size model would use ('full' for one-model reps).
      runs.append(make_run("%s-%s-%dtasks-%s" % (task, representation, n, scheduler),
                           {"task": task, "num_tasks": str(n), "scheduler": scheduler},
                           representation=representation, size="full", task=task,
                           inputs="state", aux_tasks=representation,
                           representation_size=n // 2, scheduler=scheduler))
  layout = Layout(cols="num_tasks", col_values=tuple(str(n) for n in num_tasks),
                  line="scheduler", aggregate=True,
                  title="Scheduling: %s, tasks from %s + main task" % (task, representation))
  return Sweep(name="scheduling", description=__doc__.strip().splitlines()[0], runs=tuple(runs),
               budget=budget, layout=layout, slice_keys=("task", "num_tasks", "scheduler"))
