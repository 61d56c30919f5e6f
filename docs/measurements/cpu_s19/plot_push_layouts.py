"""Where push's cubes start, per `push_layout`: a top view of sampled layouts (before settling).

  python docs/measurements/cpu_s19/plot_push_layouts.py --out=docs/figures/push_layouts.png

One panel per layout: 1,024 layouts from `SawyerBasketEnv._sample_cubes` (green, yellow, blue
dots), the MATCH targets of green (t1) and yellow (t2) with `btol`'s 2 cm circle, the +-spread
square the centres are drawn in, and the basket's inside.
"""

from absl import app, flags
import repmatters  # noqa: F401  (CPU XLA flag before jax loads)
import jax
import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt  # pylint: disable=g-import-not-at-top
import numpy as np

from repmatters import sim
from repmatters.sim import rewards, scene

_OUT = flags.DEFINE_string("out", "docs/figures/push_layouts.png", "PNG path (a PDF beside it)")
_N = flags.DEFINE_integer("layouts", 1024, "layouts per panel")

COLOURS = ("tab:green", "gold", "tab:blue")


def main(_):
  center = scene.BASKET_CENTER[:2]
  fig, axes = plt.subplots(1, 2, figsize=(9, 4.6), sharey=True)
  for ax, name in zip(axes, ("shared", "unsolved")):
    env = sim.make_env("push", impl="jax", push_layout=name)
    keys = jax.random.split(jax.random.PRNGKey(0), _N.value)
    xy = (np.asarray(jax.jit(jax.vmap(env._sample_cubes))(keys)) - center) * 100   # [N, 3, 2] cm
    for cube, colour in enumerate(COLOURS):
      ax.scatter(xy[:, cube, 0], xy[:, cube, 1], s=3, c=colour, alpha=0.35, lw=0)
    targets = (rewards.MATCH_TARGETS[:, :2] - center) * 100
    for (tx, ty), colour, label in zip(targets, COLOURS, ("t1 (green)", "t2 (yellow)")):
      ax.add_patch(plt.Circle((tx, ty), 2.0, fill=False, color=colour, lw=1.5))
      ax.plot(tx, ty, "x", color="black", ms=7)
      ax.annotate(label, (tx, ty), textcoords="offset points", xytext=(6, 6), fontsize=8)
    s = env.config.cube_spread * 100
    ax.add_patch(plt.Rectangle((-s, -s), 2 * s, 2 * s, fill=False, ls="--", color="grey"))
    h = scene.BASKET_HALF * 100
    ax.add_patch(plt.Rectangle((-h, -h), 2 * h, 2 * h, fill=False, color="black"))
    own = np.linalg.norm(xy[:, :2] - targets[None], axis=-1)                 # [N, 2]
    ax.set_title("push_layout=%s\nwithin 2 cm of own target: green %.0f%%, yellow %.0f%%"
                 % (name, 100 * np.mean(own[:, 0] < 2), 100 * np.mean(own[:, 1] < 2)),
                 fontsize=9)
    ax.set_aspect("equal")
    ax.set_xlim(-h - 1, h + 1)
    ax.set_ylim(-h - 1, h + 1)
    ax.set_xlabel("x from basket centre (cm)")
  axes[0].set_ylabel("y from basket centre (cm)")
  fig.suptitle("Push's initial cube centres, %d layouts per panel (dashed: sampling square)"
               % _N.value, fontsize=10)
  fig.tight_layout()
  fig.savefig(_OUT.value, dpi=130)
  fig.savefig(_OUT.value.rsplit(".", 1)[0] + ".pdf")
  print("wrote", _OUT.value)


if __name__ == "__main__":
  app.run(main)
