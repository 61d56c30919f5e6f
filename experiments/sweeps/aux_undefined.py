"""Colour segmentation's generated tasks without pay for a colour out of view.

Not a study of the paper: a test of why colour segmentation's Small tasks teach no lift
(docs/results.md, "Why the generated tasks teach no lift"). An empty colour mask reads 0, the
bottom of a mean's range, so the appendix formula pays a min task in full for hiding the cube;
its intentions learned to park the arm in front of the cube. Here the same tasks pay nothing on
a frame without the colour (train_agent --aux_undefined=no_reward), beside the literal formula
and the two baselines, which are the aux_tasks sweep's own runs (the same train_agent flags, so
`run_sweep` copies them from there when they are done, and trains them once either way).
"""

import dataclasses

from . import Layout, Sweep
from . import aux_tasks

REPRESENTATION = "colour_segmentation"
NO_REWARD = "no_reward"


def make(task="lift", size="small", budget=aux_tasks.BUDGET) -> Sweep:
  base = aux_tasks.make(tasks=(task,), representations=(REPRESENTATION,), sizes=(size,),
                        budget=budget)
  runs = list(base.runs)
  literal = next(r for r in runs if r.tag["condition"] == REPRESENTATION)
  # The literal-formula run's flags plus one: the only difference between the two.
  tags = dict(literal.tag, condition="%s_%s" % (REPRESENTATION, NO_REWARD))
  runs.append(dataclasses.replace(
      literal, name="%s-%s" % (literal.name, NO_REWARD),
      flags=literal.flags + ("--aux_undefined=%s" % NO_REWARD,),
      tags=tuple(sorted(tags.items()))))
  layout = Layout(cols="task", col_values=(task,),
                  title="Colour segmentation tasks: the paper's formula against no reward out "
                        "of view")
  return Sweep(name="aux_undefined", description=__doc__.strip().splitlines()[0],
               runs=tuple(runs), budget=budget, layout=layout, slice_keys=("task", "condition"))
