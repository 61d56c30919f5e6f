"""bfloat16 against float32 sampled Q on the point mass: greedy return gains after 4 chunks.

Session 24: XLA_FLAGS=--xla_cpu_use_fusion_emitters=false python3 docs/measurements/cpu_s24/bf16_point_mass_check.py
"""
import os, sys, time
sys.path.insert(0, os.getcwd())  # run from the repository root
import jax, numpy as np
from repmatters.agents import train as train_lib
from tests.agents.test_learning import CONFIG
from repmatters.agents.point_mass import PointMass
for dtype in ("float32", "bfloat16"):
  for seed in (0, 1):
    t = time.time()
    trainer = train_lib.make_train(CONFIG.replace(sampled_q_dtype=dtype), PointMass(episode_length=40))
    state = trainer.init(jax.random.PRNGKey(seed))
    ev = lambda s: np.diag(np.asarray(trainer.evaluate(s.learner.policy_params, s.learner.normalizer, jax.random.PRNGKey(7))["returns"]))
    before = ev(state)
    state = train_lib.train(trainer, None, total_env_steps=4 * trainer.steps_per_chunk, state=state)
    after = ev(state)
    print(dtype, seed, dict(zip(trainer.task_names, np.round(after - before, 2))), "%.0fs" % (time.time() - t), flush=True)
