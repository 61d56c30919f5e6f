"""A population (several seeds in one program, their envs one batch) equals the single runs of
its seeds."""

import csv
import os

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from repmatters.agents import experiment
from repmatters.agents import population
from repmatters.agents import runner
from repmatters.agents import train as train_lib
from repmatters.agents.point_mass import PointMass
from tests.agents.test_checkpoint import TINY

OVERRIDES = ["policy_torso_size=16", "policy_head_size=16", "critic_torso_size=16",
             "critic_head_size=16", "batch_size=4", "num_samples=4", "unroll_length=4",
             "iterations_per_chunk=3", "updates_per_iteration=2", "min_replay_steps=16",
             "replay_capacity=256", "switch_every=4", "eval_envs=4"]


def _close(a, b, rtol=1e-5, atol=1e-6):
  leaves_a, leaves_b = jax.tree.leaves(a), jax.tree.leaves(b)
  assert len(leaves_a) == len(leaves_b)
  for x, y in zip(leaves_a, leaves_b):
    x, y = np.asarray(x), np.asarray(y)
    if np.issubdtype(x.dtype, np.floating):
      np.testing.assert_allclose(x, y, rtol=rtol, atol=atol)
    else:
      np.testing.assert_array_equal(x, y)


def test_members_equal_the_single_runs_of_their_seeds():
  trainer = train_lib.make_train(TINY, PointMass(episode_length=8))
  pop = population.make_population(trainer, 2)
  seeds = (3, 7)
  keys = jnp.stack([jax.random.PRNGKey(s) for s in seeds])
  state = pop.init(keys)
  assert state.env_steps.shape == (2,)
  for _ in range(2):   # two chunks: the learner runs (min_replay_steps reached) in the second
    state, metrics = pop.chunk(state)
  assert np.all(np.asarray(state.learner.num_updates) > 0)
  for k, seed in enumerate(seeds):
    single = trainer.init(jax.random.PRNGKey(seed))
    for _ in range(2):
      single, single_metrics = trainer.chunk(single)
    _close(population.member_state(pop, state, k), single)
    _close(population.member(metrics, k), single_metrics)
  # Checkpoints hold members; stacking them back gives the population's state.
  restacked = population.stack_states(pop, [population.member_state(pop, state, k)
                                            for k in range(2)])
  _close(restacked, state)
  assert state.env_state.obs["features"].shape[0] == 2 * 4   # one flat batch of P x N envs
  # The members differ (different seeds), and evaluation runs per member.
  first = np.asarray(jax.tree.leaves(state.learner.policy_params)[0])  # [P, ...]
  assert not np.allclose(first[0], first[1])
  results = pop.evaluate(state.learner.policy_params, state.learner.normalizer, keys,
                         num_envs_per_task=2, tasks=(trainer.inputs.main_task,),
                         q_table=state.scheduler.q_table)
  single_results = trainer.evaluate(population.member(state.learner.policy_params, 1),
                                    population.member(state.learner.normalizer, 1), keys[1],
                                    num_envs_per_task=2, tasks=(trainer.inputs.main_task,),
                                    q_table=state.scheduler.q_table[1])
  _close(population.member(results, 1), single_results)


def test_make_population_refuses_bad_input():
  trainer = train_lib.make_train(TINY, PointMass(episode_length=8))
  with pytest.raises(ValueError, match="at least one member"):
    population.make_population(trainer, 0)
  pop = population.make_population(trainer, 2)
  with pytest.raises(ValueError, match="not a population of 2"):
    population.make_population(pop, 2)
  with pytest.raises(ValueError, match="got 1 states"):
    population.stack_states(pop, [trainer.init(jax.random.PRNGKey(0))])
  with pytest.raises(ValueError, match="got 3 keys"):
    pop.init(jnp.stack([jax.random.PRNGKey(s) for s in range(3)]))


def test_population_steps_mujoco_warp_worlds_as_one_batch():
  """MuJoCo Warp refuses a second batch axis; the population steps P x N worlds in one call."""
  pytest.importorskip("warp")
  spec = experiment.Spec(task="lift", num_envs=2, episode_length=6, physics="warp",
                         overrides=OVERRIDES[:-4] + ["unroll_length=2", "iterations_per_chunk=1",
                                                     "min_replay_steps=8", "replay_capacity=64"])
  config, env, inputs = experiment.build(spec)
  assert env.impl == "warp"
  trainer = train_lib.make_train(config, env, inputs)
  pop = population.make_population(trainer, 2)
  keys = jnp.stack([jax.random.PRNGKey(s) for s in (0, 1)])
  state, _ = pop.chunk(pop.init(keys))
  assert state.env_state.data.qpos.shape[0] == 4
  for k in range(2):
    single, _ = trainer.chunk(trainer.init(keys[k]))
    got = jax.tree_util.tree_leaves_with_path(population.member_state(pop, state, k))
    want = jax.tree.leaves(single)
    assert len(got) == len(want)
    for (path, x), y in zip(got, want):
      assert x.shape == y.shape, jax.tree_util.keystr(path)
      if "._impl." in jax.tree_util.keystr(path):
        continue  # Warp's solver scratch: the contact pool all worlds share, indices into it
      # MuJoCo Warp's sums over a different number of worlds round differently (2e-4 seen).
      np.testing.assert_allclose(np.asarray(x, np.float64), np.asarray(y, np.float64),
                                 atol=5e-3, rtol=1e-3, err_msg=jax.tree_util.keystr(path))


def _rows(path):
  with open(path) as f:
    return list(csv.DictReader(f))


def test_run_training_population_logs_checkpoints_and_resumes_per_member(tmp_path):
  spec = experiment.Spec(task="point_mass", num_envs=4, seed=5, episode_length=8,
                         overrides=OVERRIDES)
  workdirs = [str(tmp_path / ("seed_%d" % s)) for s in (5, 6)]
  chunk_steps = 4 * 4 * 3
  out = runner.run_training(spec, workdirs, total_env_steps=2 * chunk_steps,
                            stop_after_s=1e-3, progress=False)
  assert set(out["members"]) == set(workdirs) and out["env_steps"] == chunk_steps
  for k, w in enumerate(workdirs):
    assert experiment.read_spec(w).seed == 5 + k   # each member's own spec, as a single run's
    assert os.listdir(os.path.join(w, "checkpoints")) == [str(chunk_steps)]
    rows = _rows(os.path.join(w, "chunks.csv"))
    assert [int(r["env_steps"]) for r in rows] == [chunk_steps]
  # Resume both to the end, evaluating each member; then member 1's workdir resumes on its own
  # as a single run.
  out = runner.run_training(spec, workdirs, total_env_steps=2 * chunk_steps, progress=False,
                            eval_every_chunks=1)
  assert out["env_steps"] == 2 * chunk_steps and out["chunks_run"] == 1
  for w in workdirs:
    rows = _rows(os.path.join(w, "chunks.csv"))
    assert [int(r["env_steps"]) for r in rows] == [chunk_steps, 2 * chunk_steps]
    assert 0.0 <= float(rows[1]["eval/success"]) <= 1.0
    assert 0.0 <= float(rows[1]["eval/scheduled_success"]) <= 1.0
  # (A resume may pick another physics backend: it is not part of the workdir's spec.)
  single_spec = experiment.Spec(task="point_mass", num_envs=4, seed=6, episode_length=8,
                                overrides=OVERRIDES, physics="jax")
  out = runner.run_training(single_spec, workdirs[1], total_env_steps=3 * chunk_steps,
                            progress=False)
  assert out["env_steps"] == 3 * chunk_steps
  assert experiment.read_spec(workdirs[1]).physics == "jax"
  # The single run that seed 6 makes from scratch equals member 1 of the population.
  fresh = runner.run_training(single_spec, str(tmp_path / "alone"),
                              total_env_steps=2 * chunk_steps, progress=False)
  member = _rows(os.path.join(workdirs[1], "episodes.csv"))[:2]
  alone = _rows(os.path.join(str(tmp_path / "alone"), "episodes.csv"))
  for a, b in zip(member, alone):
    assert a["env_steps"] == b["env_steps"]
    np.testing.assert_allclose(float(a["return_reach"]), float(b["return_reach"]), rtol=1e-4)
  del fresh


def test_a_population_starts_each_member_from_its_own_warm_start(tmp_path):
  """Seeds carried across machines as warm starts (one per seed) go on as one program: member
  k equals the single run of its seed from its warm start."""
  from repmatters.agents import warm_start  # pylint: disable=import-outside-toplevel
  chunk_steps = 4 * 4 * 3
  spec = lambda seed: experiment.Spec(task="point_mass", num_envs=4, seed=seed, episode_length=8,
                                      overrides=OVERRIDES)
  paths = []
  for seed in (5, 6):
    first = str(tmp_path / ("first_%d" % seed))
    runner.run_training(spec(seed), first, chunk_steps, progress=False)
    paths.append(str(tmp_path / ("ws_%d.npz" % seed)))
    warm_start.export(first, paths[-1])
  workdirs = [str(tmp_path / ("seed_%d" % s)) for s in (5, 6)]
  out = runner.run_training(spec(5), workdirs, 2 * chunk_steps, progress=False,
                            warm_start=paths)
  assert out["env_steps"] == 2 * chunk_steps and out["chunks_run"] == 1, out
  returns = lambda row: [float(row[k]) for k in sorted(row) if k.startswith("return_")]
  for k, seed in enumerate((5, 6)):
    alone = str(tmp_path / ("alone_%d" % seed))
    runner.run_training(spec(seed), alone, 2 * chunk_steps, progress=False,
                        warm_start=paths[k])
    member, single = (_rows(os.path.join(w, "episodes.csv")) for w in (workdirs[k], alone))
    assert [r["env_steps"] for r in member] == [r["env_steps"] for r in single] == [
        str(2 * chunk_steps)]
    assert any(returns(member[0])), member   # something to compare
    np.testing.assert_allclose(returns(member[0]), returns(single[0]), rtol=1e-4)
  # One warm start per member, all at the same env steps.
  with pytest.raises(ValueError, match="2 workdirs need 2 warm starts"):
    runner.run_training(spec(5), [str(tmp_path / "a"), str(tmp_path / "b")], 2 * chunk_steps,
                        progress=False, warm_start=paths[:1])
  later = str(tmp_path / "later.npz")
  warm_start.export(alone, later)
  with pytest.raises(ValueError, match="different env steps"):
    runner.run_training(spec(5), [str(tmp_path / "c"), str(tmp_path / "d")], 3 * chunk_steps,
                        progress=False, warm_start=[paths[0], later])


def test_run_training_population_refuses_mixed_workdirs(tmp_path):
  spec = experiment.Spec(task="point_mass", num_envs=4, seed=0, episode_length=8,
                         overrides=OVERRIDES)
  chunk_steps = 4 * 4 * 3
  runner.run_training(spec, str(tmp_path / "a"), total_env_steps=chunk_steps, progress=False)
  with pytest.raises(ValueError, match="all its members or none"):
    runner.run_training(spec, [str(tmp_path / "a"), str(tmp_path / "b")],
                        total_env_steps=2 * chunk_steps, progress=False)
  with pytest.raises(ValueError, match="must differ"):
    runner.run_training(spec, [str(tmp_path / "c")] * 2, total_env_steps=chunk_steps,
                        progress=False)
  other = experiment.Spec(task="point_mass", num_envs=8, seed=1, episode_length=8,
                          overrides=OVERRIDES)
  runner.run_training(other, str(tmp_path / "d"), total_env_steps=chunk_steps, progress=False)
  with pytest.raises(ValueError, match="share one spec"):
    runner.run_training(spec, [str(tmp_path / "e"), str(tmp_path / "d")],
                        total_env_steps=chunk_steps, progress=False)


def test_physics_backend_names():
  spec = experiment.Spec(task="lift")
  assert experiment.physics_impl(spec) == "auto"          # the env resolves it
  assert experiment.physics_impl(experiment.Spec(physics="warp")) == "warp"
  with pytest.raises(ValueError, match="physics must be one of"):
    experiment.physics_impl(experiment.Spec(physics="bullet"))
  # An older workdir's experiment.json (no physics field) reads as 'auto'.
  assert experiment.Spec.from_dict({"task": "lift"}).physics == "auto"


def test_train_agent_refuses_bad_population_flags_before_writing(tmp_path):
  import subprocess  # pylint: disable=g-import-not-at-top
  import sys  # pylint: disable=g-import-not-at-top
  from tests.agents.test_end_to_end import ROOT  # pylint: disable=g-import-not-at-top
  env = dict(os.environ, JAX_PLATFORMS="cpu")
  for flags, message in (
      (["--physics=bullet", "--workdir=%s/s{seed}" % tmp_path], "physics"),
      (["--workdir=%s/plain" % tmp_path], "needs a {seed} field"),
      # --warm_start takes one file per seed, separated by commas
      (["--workdir=%s/s{seed}" % tmp_path, "--warm_start=%s/a.npz" % tmp_path],
       "2 workdirs need 2 warm starts"),
      (["--workdir=%s/s{seed}" % tmp_path, "--warm_start=%s/a.npz,%s/b.npz" % (tmp_path, tmp_path)],
       "no warm start file %s/a.npz" % tmp_path)):
    proc = subprocess.run([sys.executable, "experiments/train_agent.py", "--task=lift",
                           "--num_seeds=2", "--total_env_steps=1"] + flags, cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=200)
    assert proc.returncode != 0 and message in proc.stderr, proc.stderr[-2000:]
  assert os.listdir(tmp_path) == []
