"""Smoke test of the sweep runner: point_mass with a tiny agent, uniform against sacq_improved.

Trains in seconds on CPU; not a study of the paper.
"""

from . import Budget, Layout, Sweep, make_run

# Tiny agent of tests/agents/test_end_to_end.py: 8 envs x 8 unroll x 4 iterations = 256 env
# steps per chunk, so the default budget is two chunks.
TINY_OVERRIDES = ("policy_torso_size=16", "policy_head_size=16", "critic_torso_size=16",
                  "critic_head_size=16", "batch_size=8", "num_samples=4", "unroll_length=8",
                  "iterations_per_chunk=4", "updates_per_iteration=2", "min_replay_steps=128",
                  "replay_capacity=2048", "switch_every=4", "eval_envs=4")
BUDGET = Budget(env_steps=512, num_envs=8)


def make(budget=BUDGET) -> Sweep:
  runs = [make_run("point_mass-%s" % s, {"scheduler": s}, task="point_mass", inputs="state",
                   scheduler=s, episode_length=16, override=TINY_OVERRIDES)
          for s in ("uniform", "sacq_improved")]
  layout = Layout(cols="scheduler", line="scheduler", title="point_mass smoke test")
  return Sweep(name="toy", description=__doc__.strip().splitlines()[0], runs=tuple(runs),
               budget=budget, layout=layout, slice_keys=("scheduler",))
