"""Multi-device checks run by test_sharding.py in a subprocess with 4 virtual CPU devices.

    XLA_FLAGS="--xla_cpu_use_fusion_emitters=false --xla_force_host_platform_device_count=4" \
        JAX_PLATFORMS=cpu python tests/agents/sharding_check.py {update|train|divisibility|run} [dir]

Each check prints 'OK <name>' on success and raises otherwise.
"""

import sys

import repmatters  # noqa: F401  (XLA flags before jax)

import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import NamedSharding, PartitionSpec as P

from repmatters.agents import replay as replay_lib
from repmatters.agents import sharding
from repmatters.agents import train as train_lib
from repmatters.agents.config import Config
from repmatters.agents.point_mass import PointMass

TINY = Config(policy_torso_size=16, policy_head_size=16, critic_torso_size=16,
              critic_head_size=16, num_envs=8, unroll_length=4, updates_per_iteration=2,
              iterations_per_chunk=4, batch_size=8, num_samples=4, replay_capacity=256,
              min_replay_steps=32, switch_every=4, scheduler="sacq_improved")


def check_update():
  """One learner update on a batch sharded over 4 devices equals the single-device one."""
  assert jax.device_count() == 4, jax.devices()
  trainer = train_lib.make_train(TINY, PointMass(episode_length=8))
  state, _ = trainer.chunk(trainer.init(jax.random.PRNGKey(0)))  # warm replay, trained nets
  assert int(state.learner.num_updates) > 0
  batch = replay_lib.sample_sequences(state.replay, jax.random.PRNGKey(1), TINY.batch_size,
                                      TINY.sequence_length + 1)
  key = jax.random.PRNGKey(2)
  single, single_stats = jax.jit(trainer.learner.update)(state.learner, batch, key)

  mesh = sharding.make_mesh(4)
  replicated, by_batch = NamedSharding(mesh, P()), NamedSharding(mesh, P("batch"))
  learner = jax.device_put(state.learner, replicated)
  sharded_batch = jax.device_put(batch, by_batch)
  assert len(sharded_batch["action"].sharding.device_set) == 4
  update = jax.jit(trainer.learner.update, in_shardings=(replicated, by_batch, replicated),
                   out_shardings=replicated)
  multi, multi_stats = update(learner, sharded_batch, key)
  hlo = update.lower(learner, sharded_batch, key).compile().as_text()
  assert "all-reduce" in hlo, "no all-reduce in the partitioned update"
  assert not np.allclose(np.asarray(jax.tree.leaves(single.policy_params)[0]),
                         np.asarray(jax.tree.leaves(state.learner.policy_params)[0]))
  for a, b in zip(jax.tree.leaves((single, single_stats)), jax.tree.leaves((multi, multi_stats))):
    np.testing.assert_allclose(np.asarray(b), np.asarray(a), rtol=1e-5, atol=1e-6)
  print("OK update")


def check_train():
  """A few chunks on 4 devices: state stays sharded, the learner runs, metrics are finite."""
  trainer = sharding.make_sharded_train(TINY, PointMass(episode_length=8), num_devices=4)
  state = trainer.init(jax.random.PRNGKey(0))
  for _ in range(3):
    state, metrics = trainer.chunk(state)
  pos = jax.tree.leaves(state.env_state)[0]
  assert len(pos.sharding.device_set) == 4 and not pos.sharding.is_fully_replicated, pos.sharding
  assert pos.addressable_shards[0].data.shape[0] == TINY.num_envs // 4
  obs = state.replay.data["obs"]["features"]  # [S, N, F]
  assert obs.addressable_shards[0].data.shape[:2] == (obs.shape[0], TINY.num_envs // 4)
  assert state.scheduler.intention.addressable_shards[0].data.shape == (TINY.num_envs // 4,)
  assert state.learner.num_updates.sharding.is_fully_replicated
  params = jax.tree.leaves(state.learner.policy_params)[0]
  assert params.sharding.is_fully_replicated and len(params.sharding.device_set) == 4
  assert int(state.env_steps) == 3 * TINY.num_envs * TINY.unroll_length * 4
  assert int(state.learner.num_updates) > 0
  summary = train_lib.summarize_chunk(metrics, trainer.task_names)
  assert all(np.isfinite(v) for v in summary.values()), summary
  # The per-shard sampler reads every env of its block only.
  batch = jax.jit(lambda r, k: replay_lib.sample_sequences_per_shard(r, k, 8, 3, 4))(
      state.replay, jax.random.PRNGKey(0))
  assert batch["action"].shape == (8, 3, 2)
  print("OK train")


def check_divisibility():
  for bad, field in ((TINY.replace(num_envs=6), "num_envs=6"),
                     (TINY.replace(batch_size=6), "batch_size=6")):
    try:
      sharding.make_sharded_train(bad, PointMass(episode_length=8), num_devices=4)
    except ValueError as e:
      assert field in str(e) and "num_devices=4" in str(e), e
    else:
      raise AssertionError("no error for %s" % field)
  try:
    sharding.make_mesh(8)
  except ValueError as e:
    assert "num_devices=8" in str(e), e
  else:
    raise AssertionError("no error for 8 of 4 devices")
  print("OK divisibility")


def check_run(workdir):
  """run_training on 4 devices, then a resume (restore + re-shard) to a later step."""
  from repmatters.agents import experiment, runner  # pylint: disable=import-outside-toplevel
  spec = experiment.Spec(task="point_mass", num_envs=8, scheduler="sacq_improved",
                         episode_length=8, overrides=[
                             "policy_torso_size=16", "policy_head_size=16",
                             "critic_torso_size=16", "critic_head_size=16", "batch_size=8",
                             "num_samples=4", "unroll_length=4", "iterations_per_chunk=4",
                             "updates_per_iteration=2", "min_replay_steps=32",
                             "replay_capacity=256", "switch_every=4"])
  per_chunk = 8 * 4 * 4
  first = runner.run_training(spec, workdir, per_chunk, progress=False, num_devices=4)
  assert first["env_steps"] == per_chunk, first
  second = runner.run_training(spec, workdir, 3 * per_chunk, progress=False, num_devices=4)
  assert second["env_steps"] == 3 * per_chunk and second["chunks_run"] == 2, second
  assert second["num_updates"] > 0
  print("OK run")


def check_representation():
  """One Transporter train step with the batch split over 4 devices == the single-device step."""
  from repmatters import representations  # pylint: disable=import-outside-toplevel
  from repmatters.representations import synthetic  # pylint: disable=import-outside-toplevel
  from repmatters.representations import train as rep_train  # pylint: disable=import-outside-toplevel
  rep = representations.make("transporter", "full", image_size=16, filters=(4, 4, 8, 8),
                             refine_filters=8)
  batch = rep_train.device_batch(synthetic.MovingSquares(16, 8, pairs=True).sample())
  state = rep_train.create_train_state(rep, jax.random.PRNGKey(0), batch)
  step = rep_train.make_train_step(rep)
  copy = lambda tree: jax.tree.map(lambda x: jnp.array(x, copy=True), tree)  # steps donate
  sharded_state, put_batch = rep_train.data_parallel(copy(state), 4)
  split = put_batch(batch)
  assert len(split["source"].sharding.device_set) == 4
  # Gradients (what data parallelism must preserve; Adam's first step turns the ~0 gradients of
  # biases before instance norm into +-lr noise, so params are not compared).
  grad = jax.jit(jax.grad(lambda p, b: rep.loss(p, b, jax.random.PRNGKey(1))[0]))
  g1 = jax.device_get(grad(state.params, batch))
  g4 = jax.device_get(grad(sharded_state.params, split))
  scale = max(float(np.max(np.abs(g))) for g in jax.tree.leaves(g1))
  for a, b in zip(jax.tree.leaves(g1), jax.tree.leaves(g4)):
    np.testing.assert_allclose(b, a, rtol=1e-4, atol=1e-5 * scale)
  single, m1 = step(copy(state), batch)
  multi, m4 = step(sharded_state, split)
  np.testing.assert_allclose(float(m4["loss"]), float(m1["loss"]), rtol=1e-5)
  np.testing.assert_allclose(float(m4["grad_norm"]), float(m1["grad_norm"]), rtol=1e-4)
  assert int(multi.step) == int(single.step) == 1
  try:
    put_batch({"source": batch["source"][:6]})
  except ValueError as e:
    assert "not divisible by num_devices=4" in str(e)
  else:
    raise AssertionError("a batch of 6 over 4 devices must be refused")
  print("OK representation")


if __name__ == "__main__":
  checks = {"update": check_update, "train": check_train, "divisibility": check_divisibility,
            "representation": check_representation}
  for name in sys.argv[1].split(","):
    if name == "run":
      check_run(sys.argv[2])
    else:
      checks[name]()
