"""The training program against the real repmatters.sim domains.

Tracing (jax.eval_shape) checks the whole jitted program against the real env interface; a
short real run under JAX physics (the path of a device call without MuJoCo Warp) compiles and
runs it (about 80 s on a 2-core CPU, 2026-12-20).
"""

import jax
import numpy as np

from repmatters import sim
from repmatters.agents import train as train_lib
from repmatters.agents.config import Config

TINY = Config(policy_torso_size=16, policy_head_size=16, critic_torso_size=16,
              critic_head_size=16, num_envs=2, unroll_length=2, updates_per_iteration=1,
              iterations_per_chunk=1, batch_size=2, num_samples=2, replay_capacity=64,
              min_replay_steps=18, switch_every=150)


def test_lift_program_traces_with_the_real_env():
  env = sim.make_env("lift")
  trainer = train_lib.make_train(TINY, env)
  assert trainer.config.episode_length == train_lib.env_episode_length(env, -1)
  assert trainer.task_names == tuple(env.task_names)
  assert trainer.inputs.main_task == env.task_names.index(env.main_task)
  abstract = jax.eval_shape(trainer.init, jax.random.PRNGKey(0))
  features = abstract.agent_obs["features"]
  assert features.shape[0] == 2 and features.shape[1] > 10
  assert abstract.replay.data["rewards"].shape[-1] == len(env.task_names)
  new_state, metrics = jax.eval_shape(trainer.chunk, abstract)
  assert jax.tree.structure(new_state) == jax.tree.structure(abstract)
  assert metrics["return_sum"].shape == (1, len(env.task_names))


def test_lift_runs_a_few_iterations_under_jax_physics():
  env = sim.make_env("lift", impl="jax")
  trainer = train_lib.make_train(TINY.replace(iterations_per_chunk=10), env)
  state = trainer.init(jax.random.PRNGKey(0))
  state, metrics = trainer.chunk(state)
  assert int(state.env_steps) == 2 * 2 * 10
  assert int(state.learner.num_updates) > 0
  assert np.all(np.isfinite(np.asarray(metrics["critic_loss_total"])))
