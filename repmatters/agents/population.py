"""Several seeds of one training program as one jitted program (a population).

`make_population(trainer, P)` rebuilds the trainer's program with `members=P`
(train.make_train): the learner, replay and scheduler of every member run under `jax.vmap`,
and the envs of all members step as one flat batch of P x N worlds, so P seeds of a condition
share each kernel launch instead of running as P processes, with JAX or MuJoCo Warp physics
(MuJoCo Warp's calls do not batch over a second axis; one flat batch is what it steps anyway).
What that saves on a GPU: experiments/benchmark_agent.py. Member k started from key k is the
run a single trainer makes from that key.

    population = make_population(make_train(config, env), size=3)
    state = population.init(jnp.stack([jax.random.PRNGKey(s) for s in seeds]))
    state, metrics = population.chunk(state)        # metrics leaves [P, iterations, ...]
    one = member_state(population, state, 0)        # a single run's TrainState
    state = stack_states(population, [one, ...])    # back (e.g. from checkpoints)
"""

from typing import Any, Sequence

import jax
import jax.numpy as jnp

from repmatters.agents import train as train_lib


def make_population(trainer: train_lib.Trainer, size: int) -> train_lib.Trainer:
  """The trainer's program over `size` members; init takes keys [P, 2]."""
  if size < 1:
    raise ValueError("a population needs at least one member, got size=%d" % size)
  if trainer.members:
    raise ValueError("make_population needs a plain trainer from train.make_train, not a "
                     "population of %d" % trainer.members)
  return train_lib.make_train(trainer.config, trainer.env, trainer.inputs, members=size)


def member(tree: Any, k: int) -> Any:
  """Member k of a population pytree with a leading member axis (metrics, results)."""
  return jax.tree.map(lambda x: x[k], tree)


def _is_world_leaf(x: Any, rows: int) -> bool:
  # MuJoCo Warp's Data keeps some buffers shared by all worlds (its contact pool): scratch that
  # the next physics step recomputes, with a leading axis that is not the worlds'.
  return x.ndim > 0 and x.shape[0] == rows


def member_state(population: train_lib.Trainer, state: train_lib.TrainState,
                 k: int) -> train_lib.TrainState:
  """Member k's TrainState, as the plain program of its seed holds it (its N envs' worlds)."""
  n = population.config.num_envs
  rows = population.members * n
  env_state = jax.tree.map(lambda x: x[k * n:(k + 1) * n] if _is_world_leaf(x, rows) else x,
                           state.env_state)
  return member(state.replace(env_state=None), k).replace(env_state=env_state)


def stack_states(population: train_lib.Trainer,
                 states: Sequence[train_lib.TrainState]) -> train_lib.TrainState:
  """Members' TrainStates (e.g. restored checkpoints) -> the population's, on the device."""
  if len(states) != population.members:
    raise ValueError("a population of %d members got %d states"
                     % (population.members, len(states)))
  n = population.config.num_envs
  env_state = jax.tree.map(
      lambda *xs: jnp.concatenate(xs) if _is_world_leaf(xs[0], n) else xs[0],
      *[s.env_state for s in states])
  rest = jax.tree.map(lambda *xs: jnp.stack(xs), *[s.replace(env_state=None) for s in states])
  return train_lib.commit(rest.replace(env_state=env_state))
