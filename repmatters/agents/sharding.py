"""Data-parallel training over several devices with jax.sharding (XLA SPMD).

A 1-D `Mesh` over the first `num_devices` devices, axis 'batch'. TrainState leaves with an env
axis (env state, agent observations, episode trackers, per-env scheduler fields, replay data
[S, N, ...] along N) are sharded along 'batch'; everything else (params, optimiser states, duals,
normaliser, scheduler tables, counters, keys) is replicated. `chunk` is jitted with these in/out
shardings, so acting runs on each device's envs, each device samples its share of the learner
batch from its own replay shard (train.make_train(mesh=...)), and gradients of the batch-mean
losses become all-reduces inserted by XLA.

    trainer = make_sharded_train(config, env, inputs, num_devices=4)
    state = trainer.init(key)                 # already sharded
    state, metrics = trainer.chunk(state)

Multi-host: `maybe_initialize_distributed()` calls `jax.distributed.initialize()` only when the
standard variables are set (JAX_COORDINATOR_ADDRESS with JAX_NUM_PROCESSES and JAX_PROCESS_ID,
or a SLURM / Open MPI job of several tasks, which jax detects itself); `jax.devices()` then lists
every host's devices and the mesh spans them (one process per host, launched by the cluster's own
tool). Multi-host runs are untested here.
"""

import dataclasses
import os
from typing import Any, Optional

import jax
from jax.sharding import Mesh, NamedSharding, PartitionSpec as P

from repmatters.agents import schedulers
from repmatters.agents import train as train_lib

AXIS = "batch"


def maybe_initialize_distributed() -> bool:
  """jax.distributed.initialize() if a multi-process environment is declared; True if called."""
  if os.environ.get("JAX_COORDINATOR_ADDRESS"):
    kwargs = {}
    if os.environ.get("JAX_NUM_PROCESSES"):
      kwargs["num_processes"] = int(os.environ["JAX_NUM_PROCESSES"])
    if os.environ.get("JAX_PROCESS_ID"):
      kwargs["process_id"] = int(os.environ["JAX_PROCESS_ID"])
    jax.distributed.initialize(os.environ["JAX_COORDINATOR_ADDRESS"], **kwargs)
    return True
  if (int(os.environ.get("SLURM_NTASKS", "1")) > 1
      or int(os.environ.get("OMPI_COMM_WORLD_SIZE", "1")) > 1):
    jax.distributed.initialize()  # cluster auto-detection
    return True
  return False


def resolve_num_devices(num_devices: Optional[int]) -> int:
  """None or 0 -> all devices; otherwise checked against jax.device_count()."""
  available = jax.device_count()
  if not num_devices:
    return available
  if num_devices < 0 or num_devices > available:
    raise ValueError("num_devices=%d but %d devices are available" % (num_devices, available))
  return num_devices


def make_mesh(num_devices: Optional[int] = None) -> Mesh:
  """1-D mesh (axis 'batch') over the first `num_devices` devices (None: all)."""
  num_devices = resolve_num_devices(num_devices)
  return Mesh(jax.devices()[:num_devices], (AXIS,))


def check_divisible(config, num_devices: int) -> None:
  """num_envs and batch_size must split evenly over the devices."""
  for name in ("num_envs", "batch_size"):
    value = getattr(config, name)
    if value % num_devices:
      raise ValueError("%s=%d is not divisible by num_devices=%d; pick a multiple of %d"
                       % (name, value, num_devices, num_devices))


def state_shardings(state: train_lib.TrainState, mesh: Mesh) -> Any:
  """NamedSharding of every TrainState leaf (state may be abstract, e.g. from eval_shape)."""
  replicated = NamedSharding(mesh, P())
  by_env = NamedSharding(mesh, P(AXIS))  # leaves [N, ...]
  by_slot_env = NamedSharding(mesh, P(None, AXIS))  # replay leaves [S, N, ...]
  every = lambda tree, sharding: jax.tree.map(lambda _: sharding, tree)
  sched = state.scheduler
  sched_shardings = sched.replace(**{
      f.name: (by_env if f.name in schedulers.PER_ENV_FIELDS else replicated)
      for f in dataclasses.fields(sched)})
  return train_lib.TrainState(
      learner=every(state.learner, replicated),
      replay=state.replay.replace(data=every(state.replay.data, by_slot_env),
                                  insert_index=replicated, size=replicated),
      env_state=every(state.env_state, by_env),
      agent_obs=every(state.agent_obs, by_env),
      scheduler=sched_shardings,
      episodes=every(state.episodes, by_env),
      key=replicated, env_steps=replicated, iterations=replicated)


def shard_state(state: train_lib.TrainState, mesh: Mesh) -> train_lib.TrainState:
  """device_put of a (host or single-device) TrainState with `state_shardings`."""
  return jax.device_put(state, state_shardings(state, mesh))


def shard_trainer(trainer: train_lib.Trainer, mesh: Mesh) -> train_lib.Trainer:
  """The trainer with `init` and `chunk` jitted with the mesh's in/out shardings.

  `trainer` must come from make_train(..., mesh=mesh) so its learner batch is sampled per shard.
  """
  check_divisible(trainer.config, mesh.size)
  abstract = jax.eval_shape(trainer.init_fn, jax.random.PRNGKey(0))
  shardings = state_shardings(abstract, mesh)
  replicated = NamedSharding(mesh, P())
  init = jax.jit(trainer.init_fn, in_shardings=replicated, out_shardings=shardings)
  chunk = jax.jit(trainer.chunk_fn, in_shardings=(shardings,),
                  out_shardings=(shardings, replicated), donate_argnums=0)
  return dataclasses.replace(trainer, init=init, chunk=chunk)


def make_sharded_train(config, env, inputs=None,
                       num_devices: Optional[int] = None) -> train_lib.Trainer:
  """make_train over a mesh of `num_devices` devices (None: all); 1 gives plain make_train."""
  num_devices = resolve_num_devices(num_devices)
  if num_devices == 1:
    return train_lib.make_train(config, env, inputs)
  check_divisible(config, num_devices)
  mesh = make_mesh(num_devices)
  return shard_trainer(train_lib.make_train(config, env, inputs, mesh=mesh), mesh)

