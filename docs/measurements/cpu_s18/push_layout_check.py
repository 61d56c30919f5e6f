"""Push's initial layouts on CPU: how often the main task starts (half) solved, and the expert.

  python docs/measurements/cpu_s18/push_layout_check.py --out=docs/measurements/cpu_s18/push_layout.json

For each `push_layout` ("shared": the lift / stack layout; "unsolved": `repmatters/sim/layout.py`):
`match_positions` at reset over `--resets` envs (in calls of 16: larger CPU batches can deadlock
in jaxlib's batched LAPACK, `repmatters/agents/chunked_eval.py`), and the scripted expert's success
over `--expert_envs` episodes of 600 steps, with the reason of each failure it can tell: a cube
other than the one being placed within 7.5 cm of that cube's target at reset (the expert lowers
onto the exact target, so such a cube is in its way).
"""

import json
import time

from absl import app, flags
import repmatters  # noqa: F401  (CPU XLA flag before jax loads)
import jax
import numpy as np

from repmatters import sim
from repmatters.sim import expert, rewards

_RESETS = flags.DEFINE_integer("resets", 512, "resets per layout")
_EXPERT_ENVS = flags.DEFINE_integer("expert_envs", 16, "expert episodes per layout")
_SEED = flags.DEFINE_integer("seed", 0, "key of the expert's episodes")
_LAYOUTS = flags.DEFINE_list("layouts", ["shared", "unsolved"], "push_layout values to check")
_OUT = flags.DEFINE_string("out", None, "JSON path")


def main(_):
  out = {"date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()), "device": "CPU",
         "jax": jax.__version__}
  t = rewards.MATCH_TARGETS[:, :2]
  out["seed"] = _SEED.value
  for name in _LAYOUTS.value:
    env = sim.make_env("push", impl="jax", push_layout=name)
    mi = env.task_names.index("match_positions")
    reset = jax.jit(jax.vmap(env.reset))
    match, cubes = [], []
    for i in range(_RESETS.value // 16):
      st = reset(jax.random.split(jax.random.PRNGKey(1000 + i), 16))
      match.append(np.asarray(st.rewards[:, mi]))
      cubes.append(np.asarray(st.data.xpos[:, env.ids.cube_body])[..., :2])
    match, cubes = np.concatenate(match), np.concatenate(cubes)            # [R], [R, 3, 2]
    own = np.linalg.norm(cubes[:, :2] - t[None], axis=-1)                 # [R, 2]
    run = jax.jit(lambda k, e=env: expert.rollout(e, k, _EXPERT_ENVS.value, 600))
    t0 = time.time()
    _, steps = run(jax.random.PRNGKey(_SEED.value))
    wall = time.time() - t0
    success = np.asarray(steps["success"])                                 # [T, N]
    # The expert's initial states: `expert.rollout` resets with the first half of its key.
    first_half = jax.random.split(jax.random.PRNGKey(_SEED.value))[0]
    st0 = reset(jax.random.split(first_half, _EXPERT_ENVS.value))
    c0 = np.asarray(st0.data.xpos[:, env.ids.cube_body])[..., :2]          # [N, 3, 2]
    blocked = np.zeros(len(c0), bool)
    for cube, target in ((0, 0), (1, 1)):
      others = [j for j in range(3) if j != cube]
      blocked |= np.any(np.linalg.norm(c0[:, others] - t[target], axis=-1) < 0.075, axis=-1)
    fail = success[-1] < 1
    out[name] = {
        "resets": int(len(match)),
        "match_positions_at_reset_ge_1": float(np.mean(match >= 1)),
        "solved_at_reset": float(np.mean(match >= 2)),
        "green_on_target_at_reset": float(np.mean(own[:, 0] < 0.02)),
        "yellow_on_target_at_reset": float(np.mean(own[:, 1] < 0.02)),
        "median_own_target_distance_m": [float(np.median(own[:, 0])), float(np.median(own[:, 1]))],
        "expert_episodes": int(len(fail)),
        "expert_success_final": float(1 - fail.mean()),
        "expert_success_ever": float(success.max(0).mean()),
        "expert_episodes_with_a_foreign_cube_within_7.5cm_of_a_target": int(np.sum(blocked)),
        "expert_failures_with_a_foreign_cube_within_7.5cm_of_a_target": int(np.sum(fail & blocked)),
        "expert_failures_other": int(np.sum(fail & ~blocked)),
        "expert_wall_s": wall,
    }
    print(name, json.dumps(out[name]))
  if _OUT.value:
    with open(_OUT.value, "w") as f:
      json.dump(out, f, indent=2)


if __name__ == "__main__":
  app.run(main)
