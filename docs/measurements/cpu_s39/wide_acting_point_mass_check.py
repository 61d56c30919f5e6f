"""Wide acting against the default shape on the point mass: greedy return gains after 4 chunks.

Each shape N x U (envs x unroll_length) steps 128 env steps per iteration with 8 learner updates,
so every run makes the same env steps and updates; only how many envs act, and for how few steps
between learner rounds, differs (the question behind lift at 1024 x 4 instead of 256 x 16).

Session 39: XLA_FLAGS=--xla_cpu_use_fusion_emitters=false python3 docs/measurements/cpu_s39/wide_acting_point_mass_check.py
"""
import os, sys, time
sys.path.insert(0, os.getcwd())  # run from the repository root
import jax, numpy as np
from repmatters.agents import train as train_lib
from tests.agents.test_learning import CONFIG
from repmatters.agents.point_mass import PointMass
for scheduler in ("uniform", "sacq_improved"):
  for envs, unroll in ((16, 8), (64, 2), (128, 1)):
    for seed in (0, 1, 2):
      t = time.time()
      config = CONFIG.replace(num_envs=envs, unroll_length=unroll, scheduler=scheduler)
      trainer = train_lib.make_train(config, PointMass(episode_length=40))
      state = trainer.init(jax.random.PRNGKey(seed))
      def ev(s):
        r = trainer.evaluate(s.learner.policy_params, s.learner.normalizer, jax.random.PRNGKey(7))
        return np.diag(np.asarray(r["returns"])), float(np.asarray(r["success"])[-1])
      before, _ = ev(state)
      state = train_lib.train(trainer, None, total_env_steps=4 * trainer.steps_per_chunk, state=state)
      after, success = ev(state)
      print(scheduler, "%dx%d" % (envs, unroll), seed, int(state.env_steps),
            int(state.learner.num_updates),
            dict(zip(trainer.task_names, np.round(after - before, 2))),
            "reach success %.3f" % success, "%.0fs" % (time.time() - t), flush=True)
