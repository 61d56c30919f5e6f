"""What the agent sees and which rewards it learns: pluggable observation and task pipelines.

`AgentInputs.observe` maps one env observation to the agent's stored observation dict (what
the replay keeps); `AgentInputs.decode`, when set, maps a stored observation to what the networks
read (at acting time and for every sampled sequence); `AgentInputs.task_rewards` maps one stepped
env state to the rewards of all K tasks the agent learns (hindsight: every task for every step).

- inputs 'state': {'features'}; 'pixels': the networks read {'images', 'proprio'}; an env that
  observes its qpos (the Sawyer cell built with `observe_qpos=True`) stores {'qpos', 'proprio'}
  and the images are re-rendered from the qpos when read (store states, render on demand: a
  1e6-step pixel replay kept 35 GiB of three 64 px cameras' images, or 0.1 GiB of qpos), other
  envs store the images; 'embedding': {'embedding' = embed(obs), 'proprio'}, with `embed` a
  frozen representation computed at acting time.
- tasks: the env's handcrafted ones (`state.rewards`, `env.task_names`), or any TaskSet, e.g.
  the representation feature-control tasks of the paper (`feature_control_tasks`).
"""

import dataclasses
from typing import Any, Callable, Dict, Optional, Sequence, Tuple

import jax
import jax.numpy as jnp

from repmatters.agents.config import Config

Observation = Dict[str, jax.Array]
EmbedFn = Callable[[Observation], jax.Array]  # one env observation -> f32[D]
# The tasks' reading of one env observation: (z f32[D], defined bool[D] or None).
Reading = Tuple[jax.Array, Optional[jax.Array]]


class RepresentationNotReady(RuntimeError):
  """Raised when a representation lacks what the agent asks of it (its embedding range)."""


@dataclasses.dataclass(frozen=True)
class TaskSet:
  """K named tasks; `rewards(state)` gives their rewards for one stepped env state. Tasks on a
  frozen representation also give the split `rewards(state) = from_embedding(embed(state.obs),
  state)`, so a trainer can embed many worlds' frames in bounded batches (`map_worlds`). The
  reading `embed` gives is (z f32[D], defined bool[D]) for tasks that pay 0 where a dimension
  has no value, (z, None) otherwise: all of a frame's encoder work happens inside the batch."""
  names: Tuple[str, ...]
  main_task: int  # index into names
  rewards: Callable[[Any], jax.Array]  # one stepped env State -> f32[K]
  embed: Optional[Callable[[Observation], Reading]] = None  # one env observation -> Reading
  from_embedding: Optional[Callable[[Reading, Any], jax.Array]] = None  # (Reading, State) -> f32[K]


def map_worlds(fn: Callable, batch_size: int) -> Callable:
  """fn of one world -> fn of [W, ...] worlds (every leaf's leading axis), applied to at most
  `batch_size` worlds at once: a scan of vmapped batches where W exceeds it, a plain vmap
  otherwise (and for batch_size 0). Bounds the memory of an encoder run on every world."""
  vmapped = jax.vmap(fn)
  if batch_size <= 0:
    return vmapped

  def apply(*xs):
    worlds = jax.tree.leaves(xs)[0].shape[0]
    if worlds <= batch_size:
      return vmapped(*xs)
    return jax.lax.map(lambda x: fn(*x), xs, batch_size=batch_size)

  return apply


@dataclasses.dataclass(frozen=True)
class AgentInputs:
  observe: Callable[[Observation], Observation]
  tasks: TaskSet
  decode: Optional[Callable[[Observation], Observation]] = None  # stored -> network obs
  observe_encodes: bool = False  # observe runs a frozen representation (inputs 'embedding').

  def observe_worlds(self, batch_size: int) -> Callable[[Observation], Observation]:
    """observe over [W] worlds' observations; a representation's encoder sees at most
    `batch_size` of them at once."""
    return map_worlds(self.observe, batch_size if self.observe_encodes else 0)

  def embed_worlds(self, batch_size: int) -> Optional[Callable[[Observation], Reading]]:
    """The generated tasks' reading over [W] worlds' observations -> (f32[W, D], bool[W, D] or
    None), at most `batch_size` worlds' frames at once; None for tasks not made from a
    representation."""
    if self.tasks.embed is None or self.tasks.from_embedding is None:
      return None
    return map_worlds(self.tasks.embed, batch_size)

  def task_rewards_worlds(self, batch_size: int) -> Callable[[Any], jax.Array]:
    """task_rewards over [W] stepped worlds -> f32[W, K]; tasks on a representation embed at
    most `batch_size` worlds' frames at once."""
    embed = self.embed_worlds(batch_size)
    if embed is None:
      return jax.vmap(self.tasks.rewards)
    return lambda state: jax.vmap(self.tasks.from_embedding)(embed(state.obs), state)

  def network_obs(self, obs: Observation, batch_dims: int = 0) -> Observation:
    """What the networks read of stored observations with `batch_dims` leading axes."""
    if self.decode is None:
      return obs
    fn = self.decode
    for _ in range(batch_dims):
      fn = jax.vmap(fn)
    return fn(obs)

  @property
  def task_names(self) -> Tuple[str, ...]:
    return self.tasks.names

  @property
  def main_task(self) -> int:
    return self.tasks.main_task

  def task_rewards(self, state) -> jax.Array:
    return self.tasks.rewards(state)


def handcrafted_tasks(env) -> TaskSet:
  names = tuple(env.task_names)
  if env.main_task not in names:
    raise ValueError("main task %r not in %s" % (env.main_task, names))
  return TaskSet(names=names, main_task=names.index(env.main_task),
                 rewards=lambda state: state.rewards.astype(jnp.float32))


def sparse_main_task(env) -> TaskSet:
  """Only the domain's main task (the paper's no-auxiliary-task baseline)."""
  main_index = tuple(env.task_names).index(env.main_task)
  return TaskSet(names=(env.main_task,), main_task=0,
                 rewards=lambda state: state.rewards[main_index][None].astype(jnp.float32))


def feature_control_tasks(env, embed: Callable[[Observation], Any], z_min: Sequence[float],
                          z_max: Sequence[float], prefix: str = "z") -> TaskSet:
  """The main task plus, per embedding dimension i, 'max' and 'min' tasks (paper appendix).

  r_i_max = 1 - (max_i - z_i) / range_i and r_i_min = 1 - (z_i - min_i) / range_i with z clipped
  to [min_i, max_i]; dimensions with zero range are dropped. `embed` is obs -> f32[D], or obs ->
  (f32[D], bool[D]) for a representation that marks where a dimension has no value
  (`rep.obs_encode_defined`, one call on the frame): both tasks of dimension i then pay 0 on a
  frame where it is False (colour segmentation's statistics of a colour not in view: the
  appendix formula alone pays a min task in full for hiding its colour, since an empty mask
  reads 0).
  """
  z_min = jnp.asarray(z_min, jnp.float32)
  z_max = jnp.asarray(z_max, jnp.float32)
  keep = [i for i in range(z_min.shape[0]) if float(z_max[i] - z_min[i]) > 0]
  keep_idx = jnp.asarray(keep, jnp.int32)
  lo, hi = z_min[keep_idx], z_max[keep_idx]
  names = [env.main_task]
  for i in keep:
    names += ["%s%d_max" % (prefix, i), "%s%d_min" % (prefix, i)]
  main_index = tuple(env.task_names).index(env.main_task)

  def read(obs) -> Reading:
    out = embed(obs)
    if not isinstance(out, (tuple, list)):
      return out, None
    if len(out) != 2:
      raise ValueError("feature_control_tasks: embed(obs) gives f32[D] or (f32[D], bool[D]), "
                       "got a sequence of %d" % len(out))
    return tuple(out)

  def from_embedding(reading, state):  # reading: (f32[D], bool[D] or None) of state.obs
    z, defined = reading
    z = jnp.clip(z[keep_idx], lo, hi)
    span = hi - lo
    r_max = 1.0 - (hi - z) / span
    r_min = 1.0 - (z - lo) / span
    if defined is not None:
      seen = defined[keep_idx]  # bool[D kept]
      r_max, r_min = jnp.where(seen, r_max, 0.0), jnp.where(seen, r_min, 0.0)
    aux = jnp.stack([r_max, r_min], axis=-1).reshape(-1)
    return jnp.concatenate([state.rewards[main_index][None].astype(jnp.float32), aux])

  return TaskSet(names=tuple(names), main_task=0,
                 rewards=lambda state: from_embedding(read(state.obs), state),
                 embed=read, from_embedding=from_embedding)


def make_observe(config: Config, embed: Optional[EmbedFn] = None,
                 stores_qpos: bool = False) -> Callable:
  """One env observation -> stored agent observation, for config.inputs (`stores_qpos`: pixels
  kept as the env's qpos, re-rendered by `make_pixel_decoder`)."""
  if config.inputs == "state":
    return lambda obs: {"features": obs["features"]}
  if config.inputs == "pixels" and stores_qpos:
    return lambda obs: {"qpos": obs["qpos"], "proprio": obs["proprio"]}
  if config.inputs == "pixels":

    def observe_pixels(obs):
      if "images" not in obs:
        raise ValueError("inputs='pixels' needs an env with cameras (obs['images'])")
      return {"images": obs["images"], "proprio": obs["proprio"]}

    return observe_pixels
  if config.inputs == "embedding":
    if embed is None:
      raise ValueError("inputs='embedding' needs an embed(obs) -> z function")
    return lambda obs: {"embedding": embed(obs).astype(jnp.float32), "proprio": obs["proprio"]}
  raise ValueError("unknown inputs %r (state | pixels | embedding)" % config.inputs)


def make_pixel_decoder(env) -> Callable[[Observation], Observation]:
  """{'qpos' f32[nq], 'proprio'} -> {'images' u8[C, H, W, 3], 'proprio'}: the env's cameras
  rendered from the stored qpos (kinematics of the JAX MJX model, then the env's renderer)."""
  from mujoco import mjx  # pylint: disable=g-import-not-at-top
  from repmatters import render  # pylint: disable=g-import-not-at-top
  renderer = getattr(env, "renderer", None)
  if renderer is None:
    raise ValueError("inputs='pixels' needs an env with cameras to render from its qpos")
  # Kinematics runs on a JAX-MJX model: the env's own where it runs JAX physics.
  model = (env.mjx_model if getattr(env, "impl", None) == "jax"
           else mjx.put_model(env.mj_model, impl="jax"))

  def decode(obs):
    rgb = renderer(model, render.posed_data(model, obs["qpos"])).rgb
    # The env zeroes the observation of a NaN physics step (qpos too): black images, as an env
    # that renders its own images gives them for such a step.
    blank = jnp.all(obs["qpos"] == 0)
    return {"images": jnp.where(blank, jnp.zeros_like(rgb), rgb), "proprio": obs["proprio"]}

  return decode


def make_inputs(config: Config, env, embed: Optional[EmbedFn] = None,
                tasks: Optional[TaskSet] = None) -> AgentInputs:
  """The env's observations as config.inputs asks; pixels of an env that observes its qpos
  (`env.observe_qpos`) are stored as qpos and re-rendered when read."""
  stores_qpos = config.inputs == "pixels" and getattr(env, "observe_qpos", False)
  return AgentInputs(observe=make_observe(config, embed, stores_qpos),
                     tasks=tasks if tasks is not None else handcrafted_tasks(env),
                     decode=make_pixel_decoder(env) if stores_qpos else None,
                     observe_encodes=config.inputs == "embedding")


def load_representation(name: str, directory: str, size: Optional[int] = None,
                        camera: int = 0, image_size: Optional[int] = None,
                        dims: Optional[Sequence[int]] = None) -> Tuple[EmbedFn, Any]:
  """A frozen representation as embed(obs) -> z, plus the loaded model object.

  `rep, params = representations.load(name, directory, size=size, image_size=image_size)` (a
  trained checkpoint under `directory`, or the untrained colour segmentation / random
  projection), with `rep.encode(params, images u8[B, H, W, 3]) -> f32[B, D]`. The embedding is
  computed on camera `camera` of obs['images'] (u8[C, H, W, 3]). A checkpoint trained at another
  size than `image_size`, or than the images embed() is traced with, is a ValueError that names
  both sizes and --image_size. `dims` (indices into the full embedding) picks those dims in
  place of a size's selection. The returned model's `obs_encode_defined` is obs -> (f32[D],
  bool[D]) (the embedding and whether each dim has a value on the frame, in one jitted program)
  for a model that marks undefined values (`marks_undefined`), else None.
  """
  from repmatters import representations  # pylint: disable=g-import-not-at-top
  rep, params = representations.load(name, directory, size=size, image_size=image_size,
                                     dims=dims)
  expected = int(rep.image_size)

  def image_of(obs):
    if "images" not in obs:
      raise ValueError("representation %r needs an env with cameras (obs['images'])" % name)
    image = obs["images"][camera]
    if tuple(image.shape[:2]) != (expected, expected):
      raise ValueError(
          "representation %r%s takes %d px images, but the env renders %s px: pass "
          "--image_size=%d (or use a representation trained at the env's size)"
          % (name, " in %s" % directory if directory else "", expected,
             "x".join(str(d) for d in image.shape[:2]), expected))
    return image[None]  # u8[1, H, W, 3]

  def embed(obs):
    return rep.encode(params, image_of(obs))[0]

  def obs_encode_defined(obs):
    z, defined = rep.encode_defined(params, image_of(obs))
    return z[0], defined[0]

  rep.obs_encode_defined = obs_encode_defined if rep.marks_undefined else None
  return embed, rep
