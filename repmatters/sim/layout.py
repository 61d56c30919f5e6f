"""Initial cube layouts: the one sampler of lift, stack and push, and its rules.

Rules on the centres of green, yellow and blue (x, y), within +-spread of the basket centre:
- no two centres closer than `min_distance` (more than a cube's diagonal: no overlap whatever the
  yaw, room for the fingers);
- no cube within `min_distance` of a MATCH target that is not its own (blue's of both), so that
  a cube placed on its target never meets another;
- green and yellow at least `own_clearance` from their own targets. Lift and stack use 0, as
  push did until 2026-12-19 (now `push_layout="shared"`): on 512 CPU resets, 69.5% of push
  episodes then began with `match_positions` >= 1 and 3.3% already solved
  (`docs/measurements/cpu_s18/push_layout.json`). Push's default, `push_layout="unsolved"`, uses
  `push_own_clearance` (3.5 cm: outside `btol`'s 2 cm), so its main task starts unsolved.

Sampling is sequential rejection, blue first (it avoids both targets), then green, then yellow
(`order`), in independent attempts of `candidates` draws per cube; the first attempt in which
every cube found a valid draw is kept, and `FALLBACK_XY` (valid under every rule above) is the
last resort. The cube placed last, under the most constraints, lands nearer its own target: at
push's clearance yellow's own-target distance has median 3.9 cm and 90th percentile 5.4 cm,
green's 4.8 and 8.6 (`docs/measurements/cpu_s41/`). `sample_balanced_layout` places green and
yellow in a random order per reset, so neither cube is favoured (push's `push_layout="balanced"`).
"""

import jax
import jax.numpy as jnp
import numpy as np

# Offsets from the basket centre of green, yellow, blue, valid with either own clearance
# (tests/sim/test_layout.py).
FALLBACK_XY = np.array([[0.0, 0.055], [0.055, 0.0], [-0.055, -0.055]], np.float32)
_ORDER = (2, 0, 1)                                  # blue, green, yellow
_ORDER_YELLOW_FIRST = (2, 1, 0)                     # blue, yellow, green


def layout_valid(xy: jax.Array, targets: jax.Array, *, min_distance: float,
                 own_clearance: float) -> jax.Array:
  """bool[...]: the rules above. xy: [..., 3, 2] (green, yellow, blue); targets: [2, 2]
  (green's, yellow's)."""
  ok = jnp.ones(xy.shape[:-2], bool)
  for i, j in ((0, 1), (0, 2), (1, 2)):
    ok &= jnp.linalg.norm(xy[..., i, :] - xy[..., j, :], axis=-1) >= min_distance
  dist = jnp.linalg.norm(xy[..., :, None, :] - targets, axis=-1)                  # [..., 3, 2]
  own = jnp.array([[True, False], [False, True], [False, False]])
  ok &= jnp.all(jnp.where(own, dist >= own_clearance, dist >= min_distance), axis=(-2, -1))
  return ok


def sample_cube_layout(key: jax.Array, *, center: jax.Array, targets: jax.Array, spread: float,
                       min_distance: float, own_clearance: float = 0.0, attempts: int = 4,
                       candidates: int = 128, order=_ORDER) -> jax.Array:
  """f32[3, 2] centres of green, yellow, blue.

  With own_clearance 0, the default 4 attempts of 128 draws succeed on > 99.9% of keys; with
  push's 3.5 cm, 32 of 256 (`SawyerBasketEnv`'s choice for it) fell back on 0 of 4,000 keys in a
  NumPy simulation of this sampler (2026-12-19) and 16 of 256 on 0.9%.
  """
  cand = jax.random.uniform(key, (3, attempts, candidates, 2), minval=-spread,
                            maxval=spread) + center                          # [3, A, C, 2]
  t_own = {0: targets[0], 1: targets[1]}
  t_foreign = {2: (targets[0], targets[1]), 0: (targets[1],), 1: (targets[0],)}
  chosen = {}
  valid = jnp.ones(attempts, bool)
  for cube in order:
    ok = jnp.ones((attempts, candidates), bool)
    for t in t_foreign[cube]:
      ok &= jnp.linalg.norm(cand[cube] - t, axis=-1) >= min_distance
    if cube in t_own and own_clearance > 0:
      ok &= jnp.linalg.norm(cand[cube] - t_own[cube], axis=-1) >= own_clearance
    for prev in chosen.values():                      # prev: [A, 2]
      ok &= jnp.linalg.norm(cand[cube] - prev[:, None], axis=-1) >= min_distance
    idx = jnp.argmax(ok, axis=1)                      # [A]
    chosen[cube] = jnp.take_along_axis(cand[cube], idx[:, None, None], axis=1)[:, 0]
    valid &= jnp.any(ok, axis=1)
  xy = jnp.stack([chosen[0], chosen[1], chosen[2]], axis=1)                  # [A, 3, 2]
  return jnp.where(jnp.any(valid), xy[jnp.argmax(valid)], jnp.asarray(FALLBACK_XY) + center)


def sample_balanced_layout(key: jax.Array, **kwargs) -> jax.Array:
  """f32[3, 2] as `sample_cube_layout`, with green and yellow placed in a random order (even
  odds) after blue, so that their own-target distances share one distribution."""
  k_xy, k_order = jax.random.split(key)
  green_first = sample_cube_layout(k_xy, order=_ORDER, **kwargs)
  yellow_first = sample_cube_layout(k_xy, order=_ORDER_YELLOW_FIRST, **kwargs)
  return jnp.where(jax.random.bernoulli(k_order), yellow_first, green_first)
