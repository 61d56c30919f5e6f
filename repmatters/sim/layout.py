"""An initial cube layout for the push (match positions) domain in which the main task starts
unsolved (`default_config().push_layout = "unsolved"`; the default, "shared", is the lift / stack
layout).

The lift / stack layout (`SawyerBasketEnv._sample_cubes`: centres at least 7.5 cm apart and at
least 7.5 cm from any target that is not the cube's own, in a 11.6 cm square) leaves room for few
arrangements, and in most of them green or yellow sits on its own MATCH target: on 512 CPU resets
(2026-12-18) 69.5% of push episodes began with `match_positions` >= 1 and 3.3% already solved
(`docs/measurements/cpu_s18/push_layout.json`).
Here a layout of the three centres is drawn whole and kept only if
- no two centres are closer than `min_distance` (the lift / stack rule: room for the fingers),
- green and yellow are at least `own_clearance` from their own targets (outside `btol`'s 2 cm),
- no cube is within `foreign_clearance` of a target that is not its own (blue of both),
the first valid of `num_candidates` layouts is taken (uniform over the valid layouts), and a fixed
valid layout is the last resort. The scripted expert, which lowers each cube onto the exact
target, succeeds less often on these layouts (5 of 16 episodes against 16 of 16): a cube not its
own is then usually within 7.5 cm of that target and in the way.
"""

import jax
import jax.numpy as jnp
import numpy as np

# Offsets from the basket centre of green, yellow, blue: valid under the env's default rules
# (tests/sim/test_layout.py).
FALLBACK_XY = np.array([[-0.037, -0.028], [-0.008, 0.057], [0.056, -0.007]], np.float32)


def push_layout_valid(xy: jax.Array, targets: jax.Array, *, min_distance: float,
                      own_clearance: float, foreign_clearance: float) -> jax.Array:
  """bool[...]: the rules above. xy: [..., 3, 2] (green, yellow, blue); targets: [2, 2]
  (green's, yellow's)."""
  ok = jnp.ones(xy.shape[:-2], bool)
  for i, j in ((0, 1), (0, 2), (1, 2)):
    ok &= jnp.linalg.norm(xy[..., i, :] - xy[..., j, :], axis=-1) >= min_distance
  dist = jnp.linalg.norm(xy[..., :, None, :] - targets, axis=-1)                  # [..., 3, 2]
  own = jnp.array([[True, False], [False, True], [False, False]])
  ok &= jnp.all(jnp.where(own, dist >= own_clearance, dist >= foreign_clearance), axis=(-2, -1))
  return ok


def sample_push_layout(key: jax.Array, *, center: jax.Array, targets: jax.Array, spread: float,
                       min_distance: float, own_clearance: float, foreign_clearance: float,
                       num_candidates: int = 4096) -> jax.Array:
  """f32[3, 2] centres of green, yellow, blue, within +-spread of `center` in x and y."""
  xy = jax.random.uniform(key, (num_candidates, 3, 2), minval=-spread, maxval=spread) + center
  valid = push_layout_valid(xy, targets, min_distance=min_distance, own_clearance=own_clearance,
                            foreign_clearance=foreign_clearance)                  # [K]
  return jnp.where(jnp.any(valid), xy[jnp.argmax(valid)], jnp.asarray(FALLBACK_XY) + center)
