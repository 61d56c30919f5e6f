"""A jitted train step, orbax checkpoints with resume, and loading a trained model.

A checkpoint directory (`workdir/checkpoints`) holds, per saved step, the
`TrainState` and a json `meta` item: model name, size, image size, the
hyper-parameters passed to `representations.make`, the data description, and
for disentangled models the chosen dimension subsets (`selection`: {size: dims}).
`load_representation(workdir, size)` rebuilds the model and its params from it.
"""

import os
from typing import Any, Dict, Mapping, Optional, Tuple

import flax
import jax
import jax.numpy as jnp
import numpy as np
import optax
import orbax.checkpoint as ocp

from repmatters.representations import interface


@flax.struct.dataclass
class TrainState:
  step: jax.Array  # i32[]
  params: Any
  opt_state: Any
  rng: jax.Array  # u32[4]: raw data of an 'rbg' key (interface.rbg_key)


def create_train_state(rep: interface.Representation, rng: jax.Array,
                       sample_batch: Mapping[str, Any]) -> TrainState:
  init_rng, rng = jax.random.split(interface.rbg_key(rng))
  params = rep.init(init_rng, jnp.asarray(interface.batch_images(sample_batch)))
  opt_state = rep.optimizer().init(params)
  return TrainState(step=jnp.zeros((), jnp.int32), params=params, opt_state=opt_state,
                    rng=jax.random.key_data(rng))


def global_norm(tree) -> jax.Array:
  return jnp.sqrt(sum(jnp.sum(jnp.square(x)) for x in jax.tree.leaves(tree)))


def make_train_step(rep: interface.Representation):
  """-> jitted (state, batch) -> (state, metrics) of one optimiser step on rep.loss."""
  optimizer = rep.optimizer()

  def step_fn(state: TrainState, batch) -> Tuple[TrainState, Dict[str, jax.Array]]:
    rng, loss_rng = jax.random.split(jax.random.wrap_key_data(state.rng, impl="rbg"))
    (loss, metrics), grads = jax.value_and_grad(rep.loss, has_aux=True)(
        state.params, batch, loss_rng)
    updates, opt_state = optimizer.update(grads, state.opt_state, state.params)
    params = optax.apply_updates(state.params, updates)
    metrics = dict(metrics, loss=loss, grad_norm=global_norm(grads))
    return state.replace(step=state.step + 1, params=params, opt_state=opt_state,
                         rng=jax.random.key_data(rng)), metrics

  return jax.jit(step_fn, donate_argnums=(0,))


def make_train_steps(rep: interface.Representation, num_steps: int):
  """-> jitted (state, batches) -> (state, metrics of the last step): `num_steps` optimiser steps
  in one call (a lax.scan), batches stacked on a leading axis ([K, B, ...]).

  Equal to `num_steps` calls of make_train_step's function; small models (the VAEs at batch 16)
  otherwise spend most of a step in Python and dispatch.
  """
  if num_steps < 1:
    raise ValueError("num_steps must be >= 1, got %d" % num_steps)
  single = make_train_step(rep)

  def steps_fn(state: TrainState, batches) -> Tuple[TrainState, Dict[str, jax.Array]]:
    state, metrics = jax.lax.scan(lambda s, b: single(s, b), state, batches)
    return state, jax.tree.map(lambda m: m[-1], metrics)

  return jax.jit(steps_fn, donate_argnums=(0,))


def stack_batches(batch: Mapping[str, jax.Array], num_steps: int) -> Dict[str, jax.Array]:
  """A batch of K * B frames -> the same frames as K batches: [K * B, ...] -> [K, B, ...]."""
  out = {}
  for k, v in batch.items():
    if v.shape[0] % num_steps:
      raise ValueError("batch %r of %d frames does not split into %d steps"
                       % (k, v.shape[0], num_steps))
    out[k] = v.reshape((num_steps, v.shape[0] // num_steps) + v.shape[1:])
  return out


def device_batch(batch: Mapping[str, Any], keys=("images", "source", "target")) -> Dict[str, jax.Array]:
  """The image arrays of a source batch as jax arrays (other keys are dropped)."""
  return {k: jnp.asarray(batch[k]) for k in keys if k in batch}


class Checkpointer:
  """Orbax CheckpointManager of (TrainState, json meta) under `directory`.

  `create=True` (training) creates the directory; `create=False` (reading) raises
  FileNotFoundError naming it when it does not exist, and creates nothing.
  """

  def __init__(self, directory: str, max_to_keep: int = 3, create: bool = True):
    self.directory = os.path.abspath(directory)
    if not create and not os.path.isdir(self.directory):
      raise FileNotFoundError(f"no checkpoint under {self.directory}: no such directory (is the "
                              "path right? experiments/train_representation.py --workdir writes "
                              "<workdir>/checkpoints)")
    self.manager = ocp.CheckpointManager(
        self.directory, options=ocp.CheckpointManagerOptions(max_to_keep=max_to_keep,
                                                             create=create))

  def latest_step(self) -> Optional[int]:
    return self.manager.latest_step()

  def save(self, state: TrainState, meta: Mapping[str, Any], force: bool = True) -> None:
    step = int(jax.device_get(state.step))
    if step in self.manager.all_steps():
      self.manager.delete(step)  # re-saving a step (e.g. new meta after resume)
    self.manager.save(step, args=ocp.args.Composite(
        state=ocp.args.StandardSave(state), meta=ocp.args.JsonSave(dict(meta))), force=force)
    self.manager.wait_until_finished()

  def restore_meta(self, step: Optional[int] = None) -> Dict[str, Any]:
    step = self.latest_step() if step is None else step
    if step is None:
      raise FileNotFoundError(f"no checkpoint under {self.directory}")
    out = self.manager.restore(step, args=ocp.args.Composite(meta=ocp.args.JsonRestore()))
    return dict(out["meta"])

  def restore(self, template: TrainState, step: Optional[int] = None) -> TrainState:
    step = self.latest_step() if step is None else step
    if step is None:
      raise FileNotFoundError(f"no checkpoint under {self.directory}")
    # Restore onto the template's devices (this host's default device for an abstract
    # template), not the saving machine's: a GPU run's checkpoint then loads on a CPU too.
    local = jax.sharding.SingleDeviceSharding(jax.devices()[0])

    def abstract_leaf(x):
      sharding = getattr(x, "sharding", None) or local
      return jax.ShapeDtypeStruct(x.shape, x.dtype, sharding=sharding)

    abstract = jax.tree.map(abstract_leaf, template)
    out = self.manager.restore(step, args=ocp.args.Composite(state=ocp.args.StandardRestore(abstract)))
    return out["state"]

  def close(self) -> None:
    self.manager.close()


def checkpoint_dir(workdir: str) -> str:
  return os.path.join(os.path.abspath(workdir), "checkpoints")


def make_from_meta(meta: Mapping[str, Any], size: Optional[str] = None) -> interface.Representation:
  """The Representation described by a checkpoint's meta (at `size`, default its own)."""
  from repmatters import representations  # local: avoid an import cycle
  size = size or meta["size"]
  if meta["name"] in ("beta_vae_entangled", "random_projection") and size != meta["size"]:
    raise ValueError(f"{meta['name']} is a separate model per size; this one is {meta['size']}")
  overrides = dict(meta.get("overrides", {}))
  rep = representations.make(meta["name"], size, image_size=int(meta["image_size"]), **overrides)
  selection = meta.get("selection", {}).get(size)
  if rep.needs_selection:
    if selection is None:
      raise ValueError(f"checkpoint has no dimension selection for size {size!r}")
    rep = rep.with_selection(selection)
  return rep


def _is_export_only(workdir: str) -> bool:
  """Whether `workdir` holds an export (`representations.export`) and no checkpoints."""
  from repmatters.representations import export  # pylint: disable=import-outside-toplevel
  return export.is_export(workdir) and not os.path.isdir(checkpoint_dir(workdir))


def load_meta(workdir: str, step: Optional[int] = None) -> Dict[str, Any]:
  """The meta of the checkpoint in `workdir` (latest step by default), or of the export there
  (`representations.export`); creates nothing."""
  if _is_export_only(workdir):
    from repmatters.representations import export  # pylint: disable=import-outside-toplevel
    return export.read(workdir)[1]
  ckpt = Checkpointer(checkpoint_dir(workdir), create=False)
  try:
    return ckpt.restore_meta(step)
  finally:
    ckpt.close()


def check_image_size(meta: Mapping[str, Any], image_size: Optional[int], workdir: str) -> None:
  """ValueError unless the checkpoint was trained on `image_size` px images (None: any)."""
  trained = int(meta["image_size"])
  if image_size is not None and int(image_size) != trained:
    raise ValueError(
        f"the representation in {os.path.abspath(workdir)} was trained on {trained} px images, "
        f"not the requested {int(image_size)} px: pass --image_size={trained} (or train one at "
        f"{int(image_size)} px: train_representation.py --image_size={int(image_size)})")


def load_representation(workdir: str, size: Optional[str] = None, step: Optional[int] = None,
                        image_size: Optional[int] = None
                        ) -> Tuple[interface.Representation, Any]:
  """(rep, params) of the checkpoint in `workdir` (selection applied for small / medium).

  `workdir` may also be an export directory (`representations.export`: params in float16,
  read back as float32). Opening it creates nothing (FileNotFoundError names a missing
  directory); `image_size`, when given, must be the checkpoint's (ValueError naming both
  otherwise).
  """
  if not _is_export_only(workdir):
    rep, params, _, _ = load_checkpoint(workdir, size, step, image_size)
    return rep, params
  from repmatters.representations import export  # pylint: disable=import-outside-toplevel
  if step is not None:
    raise ValueError("%s is an export of one step; step=%d asks for a checkpoint" % (workdir, step))
  arrays, meta = export.read(workdir)
  check_image_size(meta, image_size, workdir)
  rep = make_from_meta(meta, size)
  s = int(meta["image_size"])
  template = jax.eval_shape(lambda: rep.init(interface.rbg_key(0),
                                             jnp.zeros((1, s, s, 3), jnp.uint8)))
  return rep, export.params_like(template, arrays, where=workdir)


def load_checkpoint(workdir: str, size: Optional[str] = None, step: Optional[int] = None,
                    image_size: Optional[int] = None
                    ) -> Tuple[interface.Representation, Any, Dict[str, Any], int]:
  """(rep, params, meta, step) of the checkpoint in `workdir` at `step` (default the latest),
  read in one pass; the checks of `load_representation`."""
  ckpt = Checkpointer(checkpoint_dir(workdir), create=False)
  try:
    step = ckpt.latest_step() if step is None else step
    meta = ckpt.restore_meta(step)
    check_image_size(meta, image_size, workdir)
    rep = make_from_meta(meta, size)
    s = int(meta["image_size"])
    sample = {"images": np.zeros((1, s, s, 3), np.uint8)}
    template = jax.eval_shape(lambda: create_train_state(rep, jax.random.PRNGKey(0), sample))
    state = ckpt.restore(template, step)
  finally:
    ckpt.close()
  return rep, state.params, meta, int(step)


def data_parallel(state: TrainState, num_devices: int):
  """(replicated state, put_batch) for data-parallel training over `num_devices` local devices.

  The state (params, optimiser state, rng) is replicated and `put_batch(batch, batch_axis=0)`
  splits every array of a batch along `batch_axis` (1 for make_train_steps' stacked
  [K, B, ...] batches) over a 1-D mesh (axis 'batch', `agents.sharding.make_mesh`); the jitted
  train step is then partitioned by XLA, which turns the batch-mean loss's gradients into an
  all-reduce. With one device both are the identity.
  """
  from jax.sharding import NamedSharding, PartitionSpec  # pylint: disable=import-outside-toplevel
  from repmatters.agents import sharding  # pylint: disable=import-outside-toplevel
  n = sharding.resolve_num_devices(num_devices)
  if n == 1:
    return state, lambda batch, batch_axis=0: batch
  mesh = sharding.make_mesh(n)
  replicated = NamedSharding(mesh, PartitionSpec())

  def put_batch(batch, batch_axis: int = 0):
    split = NamedSharding(mesh, PartitionSpec(*([None] * batch_axis + [sharding.AXIS])))
    for k, v in batch.items():
      if v.shape[batch_axis] % n:
        raise ValueError("batch %r of %d is not divisible by num_devices=%d"
                         % (k, v.shape[batch_axis], n))
    return {k: jax.device_put(v, split) for k, v in batch.items()}

  return jax.device_put(state, replicated), put_batch
