"""Orbax checkpoints of the whole training state, plus a small policy-only item.

A checkpoint step holds four items:
- 'state': the TrainState (learner params, optimiser states, duals, target params, obs
  normaliser, replay contents and metadata, env state, scheduler state, episode trackers, rng,
  counters), or the same without the replay contents when `save_replay=False` (the replay then
  restarts empty on resume and the learner waits for `min_replay_steps` again);
- 'policy': {'policy_params', 'normalizer'}, enough for evaluation;
- 'scheduler': the scheduler state alone (its Q-table for `evaluate.py --scheduled`), so that
  reading it does not read the replay;
- 'meta': JSON (config, task names, env steps, wall-clock...).
Typed PRNG key arrays are stored as their key data and rebuilt on restore. Zero-size arrays (e.g.
`data.act` of a model without activations; orbax 0.12.4 refuses to save them) are stored as a
one-element placeholder and rebuilt as zeros of their shape.
"""

import os
from typing import Any, Dict, Optional, Sequence, Tuple

import jax
import jax.numpy as jnp
import numpy as np
import orbax.checkpoint as ocp

from repmatters import pytree_npz
from repmatters.agents import replay as replay_lib
from repmatters.agents import schedulers


# TrainState subtrees (name-tuple prefixes) that belong to the running envs' episodes, not to
# what the run learned: kept fresh where a state is grafted (another physics backend, a warm start).
PER_ENV_FIELDS = (("env_state",), ("agent_obs",), ("episodes",)) + tuple(
    ("scheduler", f) for f in schedulers.PER_ENV_FIELDS)


def _is_key(x) -> bool:
  return hasattr(x, "dtype") and jax.dtypes.issubdtype(x.dtype, jax.dtypes.prng_key)


def _is_empty(x) -> bool:
  return hasattr(x, "shape") and not _is_key(x) and int(np.prod(x.shape)) == 0


def _to_saveable(tree: Any) -> Any:
  def saveable(x):
    if _is_key(x):
      return jax.random.key_data(x)
    if _is_empty(x):
      return jnp.zeros((1,), x.dtype)
    return x

  return jax.tree.map(saveable, tree)


def _abstract_saveable(tree: Any) -> Any:
  """Abstract (ShapeDtypeStruct) tree as it is stored, on the default device."""
  sharding = jax.sharding.SingleDeviceSharding(jax.devices()[0])

  def abstract(x):
    if _is_key(x):
      x = jax.eval_shape(jax.random.key_data, x)
    shape = (1,) if _is_empty(x) else x.shape
    return jax.ShapeDtypeStruct(shape, x.dtype, sharding=sharding)

  return jax.tree.map(abstract, tree)


def _from_saveable(stored: Any, like: Any) -> Any:
  def restore(x, ref):
    if _is_key(ref):
      return jax.random.wrap_key_data(x, impl=jax.random.key_impl(ref))
    if _is_empty(ref):
      return jnp.zeros(ref.shape, ref.dtype)
    return x

  return jax.tree.map(restore, stored, like)


def _lookup(tree: Any, names: Sequence[str]) -> Any:
  for n in names:
    tree = tree[int(n)] if isinstance(tree, (list, tuple)) else tree[n]
  return tree


def leaf_paths(tree: Any) -> set:
  """Leaf paths of a tree as the name tuples orbax stores them under: a restore_raw tree and
  the program's state of the same structure give the same set."""
  leaves = jax.tree_util.tree_flatten_with_path(tree)[0]
  return {pytree_npz.path_names(p) for p, _ in leaves}


def graft(fresh: Any, raw: Any, keep_fresh: Sequence[Tuple[str, ...]]) -> Any:
  """`fresh` (a state of the running program) with every leaf outside the `keep_fresh`
  subtrees (name-tuple prefixes) taken from `raw` (Checkpointer.restore_raw). Raises
  ValueError where a taken leaf is missing from `raw` or has another shape."""
  keep = [tuple(k) for k in keep_fresh]

  def pick(path, ref):
    names = pytree_npz.path_names(path)
    if any(names[:len(k)] == k for k in keep):
      return ref
    try:
      x = _lookup(raw, names)
    except (KeyError, IndexError, TypeError) as err:
      raise ValueError("checkpoint has no %s" % "/".join(names)) from err
    x = _from_saveable(x, ref)
    if getattr(x, "shape", None) != getattr(ref, "shape", None):
      raise ValueError("checkpoint's %s has shape %s, the program's %s" % (
          "/".join(names), getattr(x, "shape", None), getattr(ref, "shape", None)))
    return jnp.asarray(x, ref.dtype) if not _is_key(ref) else x

  return jax.tree_util.tree_map_with_path(pick, fresh)


def policy_tree(state) -> Dict[str, Any]:
  return {"policy_params": state.learner.policy_params, "normalizer": state.learner.normalizer}


def _strip_replay(state):
  return state.replace(replay=None)


class Checkpointer:
  """Saves / restores TrainStates under `directory` (keeps the newest `max_to_keep`)."""

  def __init__(self, directory: str, max_to_keep: int = 2, save_replay: bool = True):
    self.directory = os.path.abspath(directory)
    self.save_replay = save_replay
    options = ocp.CheckpointManagerOptions(max_to_keep=max_to_keep, create=True)
    self.manager = ocp.CheckpointManager(self.directory, options=options)

  def latest_step(self) -> Optional[int]:
    return self.manager.latest_step()

  def _existing_step(self, step: Optional[int]) -> int:
    """`step`, or the newest one when None; FileNotFoundError when there is no checkpoint."""
    step = self.latest_step() if step is None else step
    if step is None:
      raise FileNotFoundError("no checkpoint under %s" % self.directory)
    return step

  def save(self, step: int, state, meta: Dict[str, Any]) -> None:
    stored = state if self.save_replay else _strip_replay(state)
    items = {"state": ocp.args.StandardSave(_to_saveable(stored)),
             "meta": ocp.args.JsonSave(meta)}
    if hasattr(state, "learner"):
      items["policy"] = ocp.args.StandardSave(_to_saveable(policy_tree(state)))
    if hasattr(state, "scheduler"):   # small: evaluate.py --scheduled reads only this item
      items["scheduler"] = ocp.args.StandardSave(_to_saveable(state.scheduler))
    self.manager.save(step, args=ocp.args.Composite(**items))
    self.manager.wait_until_finished()

  def restore(self, like_state, step: Optional[int] = None) -> Tuple[Any, Dict[str, Any]]:
    """like_state: a TrainState or its abstract (eval_shape) version with the same structure."""
    step = self._existing_step(step)
    target = like_state if self.save_replay else _strip_replay(like_state)
    restored = self.manager.restore(
        step,
        args=ocp.args.Composite(
            state=ocp.args.StandardRestore(_abstract_saveable(target)),
            meta=ocp.args.JsonRestore()))
    state = _from_saveable(restored["state"], target)
    if not self.save_replay:
      empty = jax.tree.map(lambda x: jnp.zeros(x.shape, x.dtype), like_state.replay)
      state = state.replace(replay=replay_lib.ReplayState(
          data=empty.data, insert_index=jnp.int32(0), size=jnp.int32(0)))
    return state, restored["meta"]

  def restore_policy(self, like_policy: Dict[str, Any],
                     step: Optional[int] = None) -> Tuple[Dict[str, Any], Dict[str, Any]]:
    step = self._existing_step(step)
    restored = self.manager.restore(
        step,
        args=ocp.args.Composite(
            policy=ocp.args.StandardRestore(_abstract_saveable(like_policy)),
            meta=ocp.args.JsonRestore()))
    return _from_saveable(restored["policy"], like_policy), restored["meta"]

  def restore_raw(self, item: str = "state", step: Optional[int] = None) -> Any:
    """An item as stored (nested dicts of arrays on this host's default device), whatever
    machine or physics backend saved it: no target structure is needed, so a GPU run's
    checkpoint (MuJoCo Warp env state included) can be inspected on a CPU."""
    step = self._existing_step(step)
    path = os.path.join(self.directory, str(step), item)
    with ocp.Checkpointer(ocp.StandardCheckpointHandler()) as reader:
      metadata = reader.metadata(path)
      metadata = getattr(metadata, "item_metadata", metadata)
      out = reader.restore(path, args=ocp.args.StandardRestore(_abstract_saveable(metadata)))
    return out

  def restore_scheduler(self, step: Optional[int] = None) -> Dict[str, Any]:
    """The scheduler state of a checkpoint as stored (dict of arrays): from its small
    'scheduler' item, or (checkpoints written before that item existed) from the whole state."""
    step = self._existing_step(step)
    if os.path.isdir(os.path.join(self.directory, str(step), "scheduler")):
      return self.restore_raw("scheduler", step)
    return self.restore_raw("state", step)["scheduler"]

  def read_meta(self, step: Optional[int] = None) -> Dict[str, Any]:
    step = self.latest_step() if step is None else step
    restored = self.manager.restore(step, args=ocp.args.Composite(meta=ocp.args.JsonRestore()))
    return restored["meta"]

  def close(self) -> None:
    self.manager.close()
