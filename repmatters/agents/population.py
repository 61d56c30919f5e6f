"""Several seeds of one training program as one jitted program (a population).

Every leaf of the population's TrainState has a leading member axis [P, ...]; `init`, `chunk`
and `evaluate` are the single program's functions under `jax.vmap`, so P seeds of a condition
share each kernel launch instead of running as P processes (what that saves on a GPU:
experiments/benchmark_agent.py). Member k started from key k is the run a single trainer makes
from that key. Physics: JAX only (experiment.physics_impl).

    population = make_population(make_train(config, env), size=3)
    state = population.init(jnp.stack([jax.random.PRNGKey(s) for s in seeds]))
    state, metrics = population.chunk(state)        # metrics leaves [P, iterations, ...]
    one = member(state, 0)                          # a single run's TrainState
"""

import dataclasses
from typing import Any, Optional, Sequence

import jax
import jax.numpy as jnp

from repmatters.agents import train as train_lib


def make_population(trainer: train_lib.Trainer, size: int) -> train_lib.Trainer:
  """The trainer's program over `size` members; init takes keys [P, 2]."""
  if size < 1:
    raise ValueError("a population needs at least one member, got size=%d" % size)
  if trainer.init_fn is None or trainer.chunk_fn is None or trainer.evaluate_fn is None:
    raise ValueError("make_population needs a trainer from train.make_train (un-jitted "
                     "init_fn / chunk_fn / evaluate_fn), not an already batched or sharded one")
  jit_init = jax.jit(jax.vmap(trainer.init_fn))

  def init(keys: jax.Array) -> train_lib.TrainState:
    if keys.shape[0] != size:
      raise ValueError("population of %d members got %d keys" % (size, keys.shape[0]))
    # Committed to the device, as restored checkpoints are, so `chunk` compiles once for both.
    return jax.device_put(jit_init(keys), jax.devices()[0])

  def evaluate(policy_params: Any, normalizer: Any, keys: jax.Array,
               num_envs_per_task: int = trainer.config.eval_envs,
               tasks: Optional[Sequence[int]] = None, record_frames: bool = False,
               sample_actions: bool = False, q_table: Optional[jax.Array] = None):
    """Trainer.evaluate of every member (its params, normalizer, key and q_table [P, ...])."""
    def one(params, norm, key, table):
      return trainer.evaluate_fn(params, norm, key, num_envs_per_task=num_envs_per_task,
                                 tasks=tasks, record_frames=record_frames,
                                 sample_actions=sample_actions, q_table=table)
    return jax.vmap(one)(policy_params, normalizer, keys, q_table)

  return dataclasses.replace(
      trainer, init=init, chunk=jax.jit(jax.vmap(trainer.chunk_fn), donate_argnums=0),
      evaluate=jax.jit(evaluate, static_argnames=("num_envs_per_task", "tasks",
                                                  "record_frames", "sample_actions")),
      init_fn=None, chunk_fn=None, evaluate_fn=None)


def member(tree: Any, k: int) -> Any:
  """Member k of a population pytree (leading axis dropped)."""
  return jax.tree.map(lambda x: x[k], tree)


def stack(trees: Sequence[Any]) -> Any:
  """Members -> a population pytree (leading member axis), on the default device."""
  stacked = jax.tree.map(lambda *xs: jnp.stack(xs), *trees)
  return jax.device_put(stacked, jax.devices()[0])
