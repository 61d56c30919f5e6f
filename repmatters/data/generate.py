"""Batched, resumable generation of the representation dataset from the scripted experts.

Episodes are numbered 0..N-1 and everything about episode e (its expert, behaviour, noise, initial
state, every random draw) derives from (seed, e) alone, so a dataset is the same whatever the batch
size, and an interrupted run resumes by generating only the shards not yet finished.

Behaviours (`MODES`, drawn per episode):
  full    the domain's expert (lift / stack / push) with Gaussian action noise
  reach   the expert until its pinch point reaches the cube, then it holds still
  grasp   the expert until it has grasped the cube, then holds it closed where it is
  drop    the expert, which opens its fingers once, `drop_delay` steps into carrying, then
          recovers and tries again (drops, regrasps)
  random  smoothed random actions (AR(1) noise, per-episode correlation and scale): failures,
          empty grasps, pushes
With probability `swap_fraction` an expert episode also permutes the cubes' roles (e.g. lifting the
yellow or blue cube instead of the green one, stacking blue on green).

Per step the stored state is the one the action was taken in (the reset state at step 0); the
factors and the 8 task rewards are computed from its qpos (`states.SceneView`).
"""

import concurrent.futures
import dataclasses
import functools
import os
import time
from typing import Any, Callable, Dict, Optional, Sequence, Tuple

import jax
import jax.numpy as jnp
import numpy as np
from tqdm import tqdm

from repmatters import sim
from repmatters.data import shards
from repmatters.data import states
from repmatters.sim import expert
from repmatters.sim import scene

ALL_DOMAINS = ("lift", "stack", "push")
MODES = ("full", "reach", "grasp", "drop", "random")
FULL, REACH, GRASP, DROP, RANDOM = range(len(MODES))
PHASE_NAMES = expert.PHASE_NAMES + ("hold", "drop", "random")
HOLD_PHASE, DROP_PHASE, RANDOM_PHASE = (PHASE_NAMES.index(p) for p in ("hold", "drop", "random"))
DROP_STEPS = 16       # steps the fingers are commanded open in a drop (255 -> 51 ticks)


@dataclasses.dataclass(frozen=True)
class GenerateConfig:
  """What defines a dataset's content (all of it goes into the manifest).

  num_episodes: episodes in all.
  episode_length: steps per episode (T).
  shard_episodes: episodes per shard file.
  seed: base seed; episode e uses (seed, e).
  noise: mean Gaussian action-noise std of expert episodes (per episode: noise * U(0, 2)).
  domains: experts used, episode e gets domains[e % len(domains)].
  random_fraction: fraction of smoothed-random-action episodes.
  swap_fraction: fraction of expert episodes with permuted cube roles (uniform over the 6
    permutations). Default 1: each cube is the expert's object in a third of the expert
    episodes. At 0.3 (until session 4) yellow was lifted on 3% of the steps and a Transporter
    trained on it put a keypoint within 2 px of the yellow cube on 7% of frames (H200).
  mode_weights: relative weights of full, reach, grasp, drop among expert episodes.
  check_cameras, check_size: also store frames rendered during generation (tests, debugging).
  """
  num_episodes: int = 1700
  episode_length: int = 600
  shard_episodes: int = 100
  seed: int = 0
  noise: float = 0.1
  domains: Tuple[str, ...] = ALL_DOMAINS
  random_fraction: float = 0.1
  swap_fraction: float = 1.0
  mode_weights: Tuple[float, float, float, float] = (0.55, 0.15, 0.15, 0.15)
  check_cameras: Tuple[str, ...] = ()
  check_size: int = 16

  def __post_init__(self):
    object.__setattr__(self, "domains", tuple(self.domains))
    object.__setattr__(self, "mode_weights", tuple(float(w) for w in self.mode_weights))
    object.__setattr__(self, "check_cameras", tuple(self.check_cameras))
    bad = [d for d in self.domains if d not in ALL_DOMAINS]
    if not self.domains or bad:
      raise ValueError("domains must be a non-empty subset of %s, got %s"
                       % (ALL_DOMAINS, self.domains))
    for field in ("num_episodes", "episode_length", "shard_episodes"):
      if getattr(self, field) < 1:
        raise ValueError("%s must be >= 1, got %r (--%s)" % (field, getattr(self, field), field))
    if self.check_size < 1:
      raise ValueError("check_size must be >= 1, got %r (--check_size)" % self.check_size)
    if not (0 <= self.random_fraction <= 1 and 0 <= self.swap_fraction <= 1):
      raise ValueError("random_fraction and swap_fraction must be in [0, 1]")
    if (len(self.mode_weights) != 4 or min(self.mode_weights) < 0
        or sum(self.mode_weights) <= 0):
      raise ValueError("mode_weights: 4 non-negative weights (full, reach, grasp, drop)")
    if self.check_cameras:
      states.camera_slots(self.check_cameras)

  def to_dict(self) -> Dict[str, Any]:
    return {k: list(v) if isinstance(v, tuple) else v for k, v in dataclasses.asdict(self).items()}

  @property
  def num_shards(self) -> int:
    return -(-self.num_episodes // self.shard_episodes)

  def shard_range(self, index: int) -> Tuple[int, int]:
    lo = index * self.shard_episodes
    return lo, min(lo + self.shard_episodes, self.num_episodes)


def episode_plans(config: GenerateConfig, ids: Sequence[int]) -> Dict[str, np.ndarray]:
  """Per-episode behaviour, drawn on the host from (seed, episode id) only.

  Returns arrays [N]: domain (index into ALL_DOMAINS), mode (MODES), perm int32[N, 3] (expert role
  j -> cube), noise, rho, scale (random-action correlation and amplitude), drop_delay.
  """
  ids = np.asarray(ids, np.int64)
  n = len(ids)
  w = np.asarray(config.mode_weights, np.float64)
  w = w / w.sum()
  out = {"domain": np.zeros(n, np.int32), "mode": np.zeros(n, np.int32),
         "perm": np.tile(np.arange(3, dtype=np.int32), (n, 1)), "noise": np.zeros(n, np.float32),
         "rho": np.zeros(n, np.float32), "scale": np.zeros(n, np.float32),
         "drop_delay": np.zeros(n, np.int32)}
  for j, e in enumerate(ids):
    rng = np.random.default_rng([int(config.seed) & 0xFFFFFFFF, int(e)])
    u_random, u_swap = rng.random(2)
    expert_mode = int(rng.choice(4, p=w))
    perm = rng.permutation(3)
    out["domain"][j] = ALL_DOMAINS.index(config.domains[int(e) % len(config.domains)])
    out["mode"][j] = RANDOM if u_random < config.random_fraction else expert_mode
    if out["mode"][j] != RANDOM and u_swap < config.swap_fraction:
      out["perm"][j] = perm
    out["noise"][j] = config.noise * rng.uniform(0.0, 2.0)
    out["rho"][j] = rng.uniform(0.7, 0.97)
    out["scale"][j] = rng.uniform(0.4, 1.0)
    out["drop_delay"][j] = rng.integers(2, 30)
  return out


class _ExpertView:
  """What `expert.act` reads of an env: its domain and (here: role-permuted) privileged state."""

  def __init__(self, domain: str, privileged: Dict[str, jax.Array]):
    self.domain = domain
    self._privileged = privileged

  def privileged(self, state):
    del state
    return self._privileged


def _permute_roles(p: Dict[str, jax.Array], perm: jax.Array) -> Dict[str, jax.Array]:
  p = dict(p)
  for k in ("cube_pos", "cube_quat", "cube_xaxis", "grasped_cube"):
    p[k] = p[k][perm]
  return p


@functools.lru_cache(maxsize=8)
def programs(impl: str, num_envs: int, chunk: int, check_cameras: Tuple[str, ...] = (),
             check_size: int = 16):
  """(env, view, reset, run_chunk), jitted and cached per static setting.

  reset(seed i32[], ids i32[N], plan) -> carry
  run_chunk(carry, seed, ids, plan, t0 i32[]) -> (carry, outputs of steps t0..t0+chunk-1
    as [chunk, N, ...] arrays: the STEP_FIELDS but episode / step, and check_rgb if checking)
  """
  del num_envs  # part of the cache key: one compiled program per batch size
  env = sim.make_env("lift", impl=impl)
  view = states.SceneView(check_cameras, check_size, check_size)

  def episode_keys(seed, ids):
    base = jax.random.PRNGKey(seed)
    return jax.vmap(lambda i: jax.random.fold_in(base, i))(ids)

  def reset_one(key, plan):
    del plan
    state = env.reset(jax.random.fold_in(key, 0))
    ctl = {"stopped": jnp.zeros((), bool), "held": jnp.zeros((), jnp.int32),
           "drop_left": jnp.zeros((), jnp.int32), "dropped": jnp.zeros((), bool),
           "rand": jax.random.normal(jax.random.fold_in(key, 1), (env.action_size,))}
    return state, expert.init(env), ctl

  def step_one(carry, key, plan, t):
    state, ex, ctl = carry
    k_noise, k_rand = jax.random.split(jax.random.fold_in(jax.random.fold_in(key, 2), t))
    qpos = state.data.qpos
    d = view.kinematics(qpos)
    out = dict(view.factors(d))
    out.update(qpos=qpos, qvel=state.data.qvel, rewards=view.rewards(d))
    if view.renderer is not None:
      out["check_rgb"] = view.images(d)
    # The expert of every domain on role-permuted cubes; keep the episode's.
    p = _permute_roles(env.privileged(state), plan["perm"])
    acts, exs = zip(*[expert.act(_ExpertView(dm, p), state, ex, k_noise, 0.0)
                      for dm in ALL_DOMAINS])
    action = jnp.stack(acts)[plan["domain"]]                               # [5]
    new_ex = jax.tree.map(lambda *xs: jnp.stack(xs)[plan["domain"]], *exs)
    mode, phase = plan["mode"], new_ex["phase"]
    # reach / grasp: hold still (fingers as they are / kept closed) once the sub-goal is reached.
    stopped = ctl["stopped"] | ((mode == REACH) & (phase == expert.CLOSE)) | (
        (mode == GRASP) & (phase == expert.CARRY))
    hold = jnp.zeros(5).at[4].set(jnp.where(mode == GRASP, 1.0, 0.0))
    action = jnp.where(stopped, hold, action)
    # drop: open the fingers once, drop_delay steps into carrying.
    carrying = (phase == expert.CARRY) | (phase == expert.LOWER)
    held = ctl["held"] + (carrying & ~ctl["dropped"]).astype(jnp.int32)
    start = (mode == DROP) & ~ctl["dropped"] & (held >= plan["drop_delay"])
    drop_left = jnp.where(start, DROP_STEPS, jnp.maximum(ctl["drop_left"] - 1, 0))
    dropping = drop_left > 0
    action = jnp.where(dropping, action.at[4].set(-1.0), action)
    action = action + plan["noise"] * jax.random.normal(k_noise, (5,))
    # random: smoothed (AR(1)) random actions.
    rand = plan["rho"] * ctl["rand"] + jnp.sqrt(1.0 - plan["rho"] ** 2) * jax.random.normal(
        k_rand, (5,))
    is_random = mode == RANDOM
    action = jnp.clip(jnp.where(is_random, plan["scale"] * rand, action), -1.0, 1.0)
    out["action"] = action
    out["phase"] = jnp.select(
        [is_random, dropping, stopped],
        [jnp.int32(RANDOM_PHASE), jnp.int32(DROP_PHASE), jnp.int32(HOLD_PHASE)],
        ex["phase"]).astype(jnp.int8)
    state = env.step(state, action)
    ctl = {"stopped": stopped, "held": held, "drop_left": drop_left,
           "dropped": ctl["dropped"] | start, "rand": rand}
    return (state, new_ex, ctl), out

  def reset(seed, ids, plan):
    return jax.vmap(reset_one)(episode_keys(seed, ids), plan)

  def run_chunk(carry, seed, ids, plan, t0):
    keys = episode_keys(seed, ids)

    def body(c, i):
      return jax.vmap(step_one, in_axes=(0, 0, 0, None))(c, keys, plan, t0 + i)

    return jax.lax.scan(body, carry, jnp.arange(chunk, dtype=jnp.int32))

  return env, view, jax.jit(reset), jax.jit(run_chunk)


def _manifest(config: GenerateConfig, env, image_size: int) -> Dict[str, Any]:
  plans = episode_plans(config, np.arange(config.num_episodes))
  return {
      "format": shards.FORMAT, "version": shards.VERSION,
      "config": config.to_dict(),
      "num_episodes": config.num_episodes, "episode_length": config.episode_length,
      "shard_episodes": config.shard_episodes, "num_shards": config.num_shards,
      "complete": False, "num_steps": 0, "shards": {},
      "fields": {"step": {k: [v[0], list(v[1])] for k, v in shards.STEP_FIELDS.items()},
                 "episode": {k: [v[0], list(v[1])] for k, v in shards.EPISODE_FIELDS.items()}},
      "factor_names": list(states.FACTOR_NAMES), "reward_names": list(states.REWARD_NAMES),
      "segment_names": list(states.SEGMENT_NAMES), "phase_names": list(PHASE_NAMES),
      "mode_names": list(MODES), "domains": list(ALL_DOMAINS),
      "cameras": list(scene.CAMERA_NAMES),
      "model": {"nq": int(env.mj_model.nq), "nv": int(env.mj_model.nv),
                "timestep": float(env.config.timestep), "control_dt": float(env.config.control_dt),
                "cube_rest_z": float(scene.CUBE_REST_Z)},
      "render": {"image_size": int(image_size)},
      "counts": {
          "episodes_per_mode": {m: int(np.sum(plans["mode"] == i)) for i, m in enumerate(MODES)},
          "episodes_per_domain": {d: int(np.sum(plans["domain"] == i))
                                  for i, d in enumerate(ALL_DOMAINS) if d in config.domains},
          "episodes_with_swapped_roles": int(np.sum(np.any(plans["perm"] != np.arange(3), 1))),
          "nan_episodes": 0},
      "runs": [],
  }


def _episode_arrays(outs: Dict[str, np.ndarray], j: int, episode: int, plan, length: int):
  """One env's [T, ...] outputs + its episode fields."""
  ep = {k: v[j] for k, v in outs.items()}
  finite = np.all(np.isfinite(ep["qpos"]), 1) & np.all(np.isfinite(ep["qvel"]), 1)   # [T]
  valid = length if finite.all() else int(np.argmin(finite))
  ep["episode"] = np.full(length, episode, np.int32)
  ep["step"] = np.arange(length, dtype=np.int32)
  ep["ep_id"] = np.int32(episode)
  ep["ep_domain"] = np.int8(plan["domain"][j])
  ep["ep_mode"] = np.int8(plan["mode"][j])
  ep["ep_perm"] = plan["perm"][j].astype(np.int8)
  ep["ep_noise"] = np.float32(plan["noise"][j])
  ep["ep_valid"] = np.int32(valid)
  return ep


def _shard_arrays(episodes: Sequence[Dict[str, np.ndarray]]) -> Dict[str, np.ndarray]:
  out = {}
  for k in episodes[0]:
    if k in shards.EPISODE_FIELDS:
      out[k] = np.stack([e[k] for e in episodes])
    else:
      out[k] = np.concatenate([e[k] for e in episodes])
  for k, (dtype, _) in list(shards.STEP_FIELDS.items()) + list(shards.EPISODE_FIELDS.items()):
    out[k] = out[k].astype(dtype)
  return out


def _config_diff(old: Dict[str, Any], new: Dict[str, Any]) -> Dict[str, Tuple[Any, Any]]:
  """{key: (on disk, requested)} of the content keys that differ (num_episodes may grow)."""
  return {k: (old.get(k), v) for k, v in new.items() if k != "num_episodes" and old.get(k) != v}


def _compatible(old: Dict[str, Any], new: Dict[str, Any]) -> None:
  diff = _config_diff(old, new)
  if diff:
    raise ValueError("the output directory holds a dataset generated with a different config "
                     "(key: (on disk, requested)): %s; use another --out_dir" % diff)


def _check_sizes(num_envs: int, chunk: int, max_shards: Optional[int], image_size: int) -> None:
  """ValueError naming the argument (and flag) of a size generate() cannot use."""
  for name, value in (("num_envs", num_envs), ("chunk", chunk), ("image_size", image_size)):
    if int(value) < 1:
      raise ValueError("%s must be >= 1, got %r (--%s)" % (name, value, name))
  if max_shards is not None and int(max_shards) < 1:
    raise ValueError("max_shards must be >= 1 or None (all), got %r (--max_shards: 0 for all)"
                     % max_shards)


def generate(out_dir: str, config: GenerateConfig, *, num_envs: int = 1024, impl: str = "auto",
             chunk: int = 50, max_shards: Optional[int] = None, image_size: int = 64,
             progress: bool = True, log: Callable[[str], None] = print) -> Dict[str, Any]:
  """Generates (or resumes) the dataset in `out_dir`.

  Finished shards listed in the manifest whose checksum matches are skipped; a listed shard that
  is missing, truncated or fails its checksum is reported by name and generated again.

  Args:
    out_dir: dataset directory (created).
    config: what to generate.
    num_envs: episodes simulated in parallel.
    impl: MJX implementation, "jax" | "warp" | "auto".
    chunk: steps per jitted scan (progress granularity).
    max_shards: stop after writing this many shards (None: all).
    image_size: default render size recorded in the manifest for readers.
    progress: show a tqdm bar (steps/s).
    log: where messages go.

  Returns:
    {'manifest', 'written', 'skipped', 'repaired' {name: reason}, 'steps', 'wall_s',
     'steps_per_s', 'steady_steps_per_s' (after the first wave, i.e. without compilation)}.
  """
  _check_sizes(num_envs, chunk, max_shards, image_size)   # before anything is written
  os.makedirs(out_dir, exist_ok=True)
  impl = sim.resolve_impl(impl)
  length = config.episode_length
  chunk = max(1, min(chunk, length))
  env, _, reset_fn, chunk_fn = programs(impl, num_envs, chunk, config.check_cameras,
                                        config.check_size)
  manifest = _manifest(config, env, image_size)
  skipped, repaired = [], {}
  old = (shards.read_manifest(out_dir)
         if os.path.exists(os.path.join(out_dir, shards.MANIFEST)) else None)
  diff = _config_diff(old["config"], manifest["config"]) if old is not None else {}
  if diff and not old.get("shards"):
    # Nothing was finished under the old config (e.g. a run that failed at once): start over.
    log("%s has no finished shard of its earlier config %s; starting over with the requested one"
        % (out_dir, diff))
    old = None
  if old is not None:
    _compatible(old["config"], manifest["config"])
    manifest["runs"] = old.get("runs", [])
    manifest["counts"]["nan_episodes"] = 0
    for name, rec in old["shards"].items():
      if rec["index"] >= config.num_shards or list(rec["episodes"]) != list(
          config.shard_range(rec["index"])):
        repaired[name] = "episode range changed"
        continue
      try:
        shards.check_shard(out_dir, rec)
      except shards.CorruptShardError as e:
        repaired[name] = e.reason
        log("WARNING: %s; generating it again" % e)
        continue
      manifest["shards"][name] = rec
      manifest["counts"]["nan_episodes"] += rec.get("nan_episodes", 0)
      skipped.append(name)
  manifest["num_steps"] = sum(r["steps"] for r in manifest["shards"].values())
  done = {r["index"] for r in manifest["shards"].values()}
  todo = [i for i in range(config.num_shards) if i not in done]
  if max_shards is not None:
    todo = todo[:max_shards]
  if skipped:
    log("resuming %s: %d finished shards verified and skipped, %d to generate"
        % (out_dir, len(skipped), len(todo)))
  shards.write_manifest(out_dir, manifest)

  pending = [e for i in todo for e in range(*config.shard_range(i))]
  remaining = {i: config.shard_range(i)[1] - config.shard_range(i)[0] for i in todo}
  buffers: Dict[int, Dict[int, Dict[str, np.ndarray]]] = {i: {} for i in todo}
  written = []

  def write(index, episodes):
    arrays = _shard_arrays([episodes[e] for e in sorted(episodes)])
    rec = shards.write_shard(out_dir, index, arrays)
    rec["episodes"] = list(config.shard_range(index))
    rec["impl"] = impl
    rec["nan_episodes"] = int(np.sum(arrays["ep_valid"] < length))
    manifest["shards"][rec["name"]] = rec
    manifest["num_steps"] = sum(r["steps"] for r in manifest["shards"].values())
    manifest["counts"]["nan_episodes"] += rec["nan_episodes"]
    manifest["complete"] = len(manifest["shards"]) == config.num_shards
    shards.write_manifest(out_dir, manifest)
    written.append(rec["name"])

  n_chunks = -(-length // chunk)
  t_start = time.time()
  t_first = None
  steps_done = 0
  futures = []
  bar = tqdm(total=len(pending) * length, unit="step", unit_scale=True, desc="generate",
             disable=not progress, smoothing=0.1)
  with concurrent.futures.ThreadPoolExecutor(max_workers=1) as writer:
    for w0 in range(0, len(pending), num_envs):
      ids = pending[w0:w0 + num_envs]
      real = len(ids)
      ids = np.asarray(ids + [ids[-1]] * (num_envs - real), np.int32)
      plan = episode_plans(config, ids)
      seed = np.int32(config.seed & 0x7FFFFFFF)
      carry = reset_fn(seed, ids, plan)
      host = []

      def fetch(out):
        host.append(jax.device_get(out))                              # blocks on that chunk
        bar.update(real * (min(length, len(host) * chunk) - min(length, (len(host) - 1) * chunk)))

      prev = None
      for c in range(n_chunks):
        carry, out = chunk_fn(carry, seed, ids, plan, np.int32(c * chunk))   # async dispatch
        if prev is not None:
          fetch(prev)                                                 # overlaps chunk c
        prev = out
      fetch(prev)
      outs = {k: np.swapaxes(np.concatenate([h[k] for h in host])[:length], 0, 1)
              for k in host[0]}                                       # [N, T, ...]
      steps_done += real * length
      if t_first is None:
        t_first = time.time()
        steps_first = steps_done
      for j in range(real):
        e = int(ids[j])
        index = e // config.shard_episodes
        buffers[index][e] = _episode_arrays(outs, j, e, plan, length)
        remaining[index] -= 1
        if remaining[index] == 0:
          futures.append(writer.submit(write, index, buffers.pop(index)))
      for f in futures:
        if f.done():
          f.result()                                                  # raise writer errors early
      bar.set_postfix(shards=len(written))
    for f in futures:
      f.result()
  bar.close()
  wall = time.time() - t_start
  steady = ((steps_done - steps_first) / max(time.time() - t_first, 1e-9)
            if t_first is not None and steps_done > steps_first else float("nan"))
  run = {"started": time.strftime("%Y-%m-%d %H:%M:%S", time.localtime(t_start)),
         "impl": impl, "num_envs": num_envs, "device": str(jax.devices()[0]),
         "steps": steps_done, "wall_s": round(wall, 3),
         "steps_per_s": round(steps_done / max(wall, 1e-9), 1),
         "steady_steps_per_s": None if np.isnan(steady) else round(steady, 1),
         "written": written, "skipped": skipped}
  manifest["runs"].append(run)
  manifest["complete"] = len(manifest["shards"]) == config.num_shards
  shards.write_manifest(out_dir, manifest)
  return {"manifest": manifest, "written": written, "skipped": skipped, "repaired": repaired,
          "steps": steps_done, "wall_s": wall, "steps_per_s": run["steps_per_s"],
          "steady_steps_per_s": steady}
