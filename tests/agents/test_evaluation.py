"""Greedy evaluation statistics on an env whose success is scripted by the step count."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from repmatters.agents import experiment
from repmatters.agents import runner
from repmatters.agents import train as train_lib
from repmatters.agents.config import Config
from repmatters.agents.point_mass import PointMass

TINY = Config(policy_torso_size=8, policy_head_size=8, critic_torso_size=8, critic_head_size=8,
              num_envs=2, unroll_length=2, updates_per_iteration=1, iterations_per_chunk=1,
              batch_size=2, num_samples=2, replay_capacity=64, min_replay_steps=8,
              switch_every=4, scheduler="uniform")


class ScriptedSuccess(PointMass):
  """Success (and the main 'reach' reward) is 1 exactly on steps k with k % 4 == 0."""

  def step(self, state, action):
    stepped = super().step(state, action)
    k = stepped.info["step"]
    s = (k % 4 == 0).astype(jnp.float32)
    rewards = stepped.rewards.at[2].set(0.5 + 0.5 * s)  # main reward 1 on success, else 0.5
    return stepped.replace(rewards=rewards, reward=rewards[2],
                           info={"step": k, "success": s})


def test_success_at_end_any_tail_and_final_reward():
  # 40 steps: the tail is the last 4 steps (k = 37..40); only k = 40 succeeds there.
  trainer = train_lib.make_train(TINY, ScriptedSuccess(episode_length=40))
  state = trainer.init(jax.random.PRNGKey(0))
  out = jax.device_get(trainer.evaluate(state.learner.policy_params, state.learner.normalizer,
                                        jax.random.PRNGKey(1), num_envs_per_task=3))
  np.testing.assert_array_equal(out["tasks"], [0, 1, 2])
  np.testing.assert_allclose(out["success"], 1.0)
  np.testing.assert_allclose(out["success_any"], 1.0)
  np.testing.assert_allclose(out["success_tail"], 0.25)
  np.testing.assert_allclose(out["final_main_reward"], 1.0)
  # Success by step: the scan's step t steps the env to k = t + 1, a success where k % 4 == 0.
  expected = (np.arange(1, 41) % 4 == 0).astype(np.float32)
  assert out["success_by_step"].shape == (3, 40)
  np.testing.assert_allclose(out["success_by_step"], np.broadcast_to(expected, (3, 40)))
  # 38 steps: the episode ends on k = 38 (no success); the tail (38 // 10 = 3 steps, k = 36..38)
  # holds one success, k = 36.
  trainer = train_lib.make_train(TINY, ScriptedSuccess(episode_length=38))
  state = trainer.init(jax.random.PRNGKey(0))
  out = jax.device_get(trainer.evaluate(state.learner.policy_params, state.learner.normalizer,
                                        jax.random.PRNGKey(1), num_envs_per_task=2))
  np.testing.assert_allclose(out["success"], 0.0)
  np.testing.assert_allclose(out["success_any"], 1.0)
  np.testing.assert_allclose(out["success_tail"], 1.0 / 3.0, rtol=1e-6)
  np.testing.assert_allclose(out["final_main_reward"], 0.5)


def test_sampled_actions_follow_the_policy_noise():
  trainer = train_lib.make_train(TINY, PointMass(episode_length=20))
  state = trainer.init(jax.random.PRNGKey(0))
  ev = lambda key, sample: jax.device_get(trainer.evaluate(
      state.learner.policy_params, state.learner.normalizer, jax.random.PRNGKey(key),
      num_envs_per_task=4, sample_actions=sample))["returns"]
  greedy, sampled = ev(1, False), ev(1, True)
  assert not np.allclose(greedy, sampled)           # noise of std init_std moves the episodes
  np.testing.assert_array_equal(sampled, ev(1, True))  # same key, same episodes
  assert not np.allclose(sampled, ev(2, True))


def test_pinned_envs_episode_statistics():
  # 2 envs, the first pinned to the main task; 38-step episodes end without success (k = 38),
  # with success at some step; one chunk of 40 steps ends one episode per env.
  config = TINY.replace(main_task_fraction=0.5, iterations_per_chunk=20)
  trainer = train_lib.make_train(config, ScriptedSuccess(episode_length=38))
  _, metrics = trainer.chunk(trainer.init(jax.random.PRNGKey(0)))
  out = train_lib.summarize_chunk(metrics, trainer.task_names)
  assert out["episodes"] == 2 and out["pinned_episodes"] == 1
  assert out["pinned_success"] == 0.0 and out["pinned_success_any"] == 1.0
  unpinned = train_lib.summarize_chunk(
      train_lib.make_train(TINY.replace(iterations_per_chunk=20),
                           ScriptedSuccess(episode_length=38)).chunk(
          trainer.init(jax.random.PRNGKey(0)))[1], trainer.task_names)
  assert "pinned_episodes" not in unpinned


def test_scheduled_episodes_follow_the_tables_best_row_then_the_main_task():
  # 12 steps in segments of 4: H = 3 segments, keys of the last 2 intentions (base K + 1 = 4).
  config = TINY.replace(scheduler="sacq")
  trainer = train_lib.make_train(config, PointMass(episode_length=12))
  sched = trainer.scheduler
  state = trainer.init(jax.random.PRNGKey(0))
  q = np.zeros((1, sched.num_segments, sched.num_prefixes, 3), np.float32)
  q[0, 0, 0] = [0.1, 0.3, 0.2]          # segment 0 (no prefix): 'right'
  q[0, 1, 1 + 1] = [0.4, 0.0, 0.1]      # segment 1 after 'right': 'near'
  # segment 2 after ('right', 'near'): code (0 + 1) + (1 + 1) * 4 = 9 never visited -> main.
  q[0, 2, 3] = [0.9, 0.0, 0.0]          # a row of another prefix is not read
  out = jax.device_get(trainer.evaluate(state.learner.policy_params, state.learner.normalizer,
                                        jax.random.PRNGKey(1), num_envs_per_task=2, tasks=(2,),
                                        q_table=jnp.asarray(q)))
  np.testing.assert_array_equal(out["intentions"], [[1, 0, 2], [1, 0, 2]])
  np.testing.assert_array_equal(out["tasks"], [2])
  with np.testing.assert_raises(ValueError):
    trainer.evaluate(state.learner.policy_params, state.learner.normalizer,
                     jax.random.PRNGKey(1), num_envs_per_task=2, tasks=(0, 2),
                     q_table=jnp.asarray(q))


def test_scheduled_and_unscheduled_episodes_in_one_batch():
  config = TINY.replace(scheduler="sacq")
  trainer = train_lib.make_train(config, PointMass(episode_length=12))
  state = trainer.init(jax.random.PRNGKey(0))
  q = np.zeros((1, trainer.scheduler.num_segments, trainer.scheduler.num_prefixes, 3), np.float32)
  q[0, 0, 0] = [0.1, 0.3, 0.2]          # 'right', then 'near', then the main task (above)
  q[0, 1, 2] = [0.4, 0.0, 0.1]
  ev = lambda n, **kw: jax.device_get(trainer.evaluate(
      state.learner.policy_params, state.learner.normalizer, jax.random.PRNGKey(1),
      num_envs_per_task=n, tasks=(2,), **kw))
  both = ev(1, q_table=jnp.asarray(q), unscheduled_too=True)
  scheduled = ev(1, q_table=jnp.asarray(q))
  np.testing.assert_array_equal(both["tasks"], [2, 2])
  # Row 0 is the scheduled evaluation alone (same reset key); row 1 runs the main policy.
  np.testing.assert_array_equal(both["intentions"], [[1, 0, 2], [-1, -1, -1]])
  np.testing.assert_allclose(both["returns"][0], scheduled["returns"][0], rtol=1e-6)
  # Row 1's env has reset key child 1: the greedy evaluation of envs (0, 1) less that of env 0.
  greedy_1, greedy_2 = ev(1), ev(2)
  np.testing.assert_allclose(both["returns"][1],
                             2 * greedy_2["returns"][0] - greedy_1["returns"][0], rtol=1e-5,
                             atol=1e-5)
  with np.testing.assert_raises(ValueError):
    ev(1, unscheduled_too=True)


class PrivilegedPointMass(PointMass):
  """Point mass with the Sawyer cell's privileged keys: the TCP is (x, y, step), the green cube
  sits at height x."""

  def privileged(self, state):
    pos, k = state.data["pos"], state.info["step"].astype(jnp.float32)
    return {"tcp": jnp.stack([pos[0], pos[1], k]),
            "cube_pos": jnp.stack([jnp.stack([0.0, 0.0, pos[0]])] * 3),
            "grasp": (pos[1] > 0).astype(jnp.float32), "finger_ticks": 2.0 * k}


def test_trace_follows_the_first_envs_step_by_step(tmp_path):
  trainer = train_lib.make_train(TINY, PrivilegedPointMass(episode_length=12))
  state = trainer.init(jax.random.PRNGKey(0))
  out = jax.device_get(trainer.evaluate(state.learner.policy_params, state.learner.normalizer,
                                        jax.random.PRNGKey(1), num_envs_per_task=3,
                                        tasks=(2,), trace_envs=2))
  trace = out["trace"]
  assert trace["tcp_z"].shape == (12, 2) and trace["action"].shape == (12, 2, 2)
  # The scan's step t records the state after the env's step k = t + 1.
  np.testing.assert_allclose(trace["tcp_z"], np.broadcast_to(np.arange(1, 13)[:, None], (12, 2)))
  np.testing.assert_allclose(trace["finger_ticks"], 2.0 * trace["tcp_z"])
  np.testing.assert_allclose(trace["yellow_z"], trace["green_z"])
  np.testing.assert_allclose(trace["tcp_x"], trace["green_z"])  # (the point's x, both)
  assert set(np.unique(trace["grasp"])) <= {0.0, 1.0}
  assert np.all(np.abs(trace["action"]) <= 1.0)
  # The cube height is the point's x, and step t's action moved it from step t - 1's.
  z = np.asarray(trace["green_z"])
  np.testing.assert_allclose(z[1:], np.clip(z[:-1] + 0.1 * trace["action"][1:, :, 0], -1, 1),
                             atol=1e-5)
  # The CSV: one row per (step, env), the actions as columns.
  from repmatters.agents import runner
  path = str(tmp_path / "trace.csv")
  runner.write_trace(trace, path)
  rows = open(path).read().splitlines()
  np.testing.assert_array_equal(trace["intention"], 2)
  assert trace["rewards"].shape == (12, 2, 3) and "z" not in trace   # no representation's tasks
  runner.write_trace(trace, path, ("near", "right", "reach"))
  rows = open(path).read().splitlines()
  assert rows[0] == ("step,env,tcp_z,green_z,grasp,finger_ticks,tcp_x,tcp_y,green_x,green_y,"
                     "yellow_x,yellow_y,yellow_z,action_0,action_1,intention,reward_near,"
                     "reward_right,reward_reach")
  assert len(rows) == 1 + 12 * 2 and rows[3].startswith("1,0,2,")
  assert rows[3].split(",")[15] == "2"
  with pytest.raises(ValueError, match="2 task names for 3"):
    runner.write_trace(trace, path, ("near", "right"))


def test_trace_follows_each_listed_task_and_the_generated_tasks_embedding(tmp_path):
  """With several tasks listed the trace holds the first n envs of each (task-major), and for
  tasks made from an embedding the embedding itself, from which its rewards follow."""
  from repmatters.agents.inputs import feature_control_tasks, make_inputs
  env = PrivilegedPointMass(episode_length=6)
  tasks = feature_control_tasks(env, lambda obs: obs["features"][:2],  # z = the point's (x, y)
                                z_min=[-0.5, -1.0], z_max=[0.5, 1.0])
  trainer = train_lib.make_train(TINY, env, make_inputs(TINY, env, tasks=tasks))
  assert trainer.task_names == ("reach", "z0_max", "z0_min", "z1_max", "z1_min")
  state = trainer.init(jax.random.PRNGKey(0))
  out = jax.device_get(trainer.evaluate(state.learner.policy_params, state.learner.normalizer,
                                        jax.random.PRNGKey(1), num_envs_per_task=3,
                                        tasks=(0, 1, 4), trace_envs=3))
  trace = out["trace"]
  assert trace["tcp_z"].shape == (6, 9) and trace["z"].shape == (6, 9, 2)
  np.testing.assert_array_equal(trace["intention"], np.repeat([[0, 1, 4]], 3, axis=1)[[0] * 6])
  z = trace["z"]
  np.testing.assert_allclose(z[..., 0], trace["green_z"])   # x, as the privileged cube height
  np.testing.assert_allclose(z[..., 1], trace["tcp_y"])
  z0 = np.clip(z[..., 0], -0.5, 0.5)
  np.testing.assert_allclose(trace["rewards"][..., 1], z0 + 0.5, atol=1e-6)   # z0_max
  np.testing.assert_allclose(trace["rewards"][..., 4], (1.0 - z[..., 1]) / 2.0, atol=1e-6)
  # Every env traced: its rewards summed over the episode, averaged per listed task, are the
  # evaluation's returns.
  per_row = trace["rewards"].sum(0).reshape(3, 3, 5).mean(1)   # [listed, K]
  np.testing.assert_allclose(per_row, out["returns"], rtol=1e-5)
  with pytest.raises(ValueError, match="trace_envs=4 must lie in"):
    trainer.evaluate(state.learner.policy_params, state.learner.normalizer,
                     jax.random.PRNGKey(1), num_envs_per_task=3, tasks=(0,), trace_envs=4)
  path = str(tmp_path / "trace.csv")
  runner.write_trace(trace, path, trainer.task_names)
  rows = open(path).read().splitlines()
  assert rows[0].endswith(",intention,reward_reach,reward_z0_max,reward_z0_min,reward_z1_max,"
                          "reward_z1_min,z_0,z_1")
  assert len(rows) == 1 + 6 * 9


def test_trace_needs_privileged_state():
  trainer = train_lib.make_train(TINY, PointMass(episode_length=4))
  state = trainer.init(jax.random.PRNGKey(0))
  try:
    trainer.evaluate(state.learner.policy_params, state.learner.normalizer,
                     jax.random.PRNGKey(1), num_envs_per_task=2, trace_envs=1)
  except ValueError as e:
    assert "privileged" in str(e)
  else:
    raise AssertionError("a trace of an env without privileged state ran")


def test_a_gif_of_other_cameras_only_for_a_policy_that_sees_no_images(tmp_path):
  """--gif_cameras / --gif_image_size: refused, before anything loads, where the policy's
  inputs would change (pixels, a representation) or no GIF is asked for."""
  for name, spec in [("pixels", experiment.Spec(task="lift", inputs="pixels")),
                     ("monet", experiment.Spec(task="lift", inputs="monet")),
                     ("aux", experiment.Spec(task="lift", aux_tasks="monet"))]:
    experiment.write_spec(str(tmp_path / name), spec)
    with pytest.raises(ValueError, match="sees its cameras' images"):
      runner.run_evaluation(str(tmp_path / name), gif_path=str(tmp_path / "x.gif"),
                            gif_image_size=128)
  experiment.write_spec(str(tmp_path / "state"), experiment.Spec(task="lift"))
  with pytest.raises(ValueError, match="give a GIF path"):
    runner.run_evaluation(str(tmp_path / "state"), gif_cameras=["front_right"])
  experiment.write_spec(str(tmp_path / "pm"), experiment.Spec(task="point_mass"))
  with pytest.raises(ValueError, match="no cameras to choose"):
    runner.run_evaluation(str(tmp_path / "pm"), gif_path=str(tmp_path / "x.gif"),
                          gif_cameras=["front_left"])
