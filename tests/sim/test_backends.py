"""impl="jax" and impl="warp" (MuJoCo Warp, CPU backend here) agree on the same model/controls."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from mujoco import mjx

from repmatters.sim import scene

warp = pytest.importorskip("warp")


def test_warp_and_jax_agree_over_a_short_horizon():
  m = scene.build_mj_model()
  ids = scene.SceneIds(m)
  qpos = np.array(m.qpos0)
  qpos[ids.arm_qpos] = scene.HOME_QPOS
  ctrl = np.zeros(m.nu, np.float32)
  ctrl[:7] = scene.HOME_QPOS + 0.05
  ctrl[7:] = 0.01
  results = {}
  for impl in ("jax", "warp"):
    mx = mjx.put_model(m, impl=impl)
    kw = dict(naconmax=256, njmax=300) if impl == "warp" else {}
    d = mjx.make_data(m, impl=impl, **kw)
    d = d.replace(qpos=jnp.asarray(qpos), ctrl=jnp.asarray(ctrl))
    run = jax.jit(lambda dd: jax.lax.fori_loop(0, 30, lambda _, x: mjx.step(mx, x), dd))
    d = run(d)
    results[impl] = (np.asarray(d.qpos), np.asarray(d.xpos[ids.cube_body]))
  # Agreement within 5% of each joint's motion (+0.2 mrad): measured 2.3% worst (wrist, 2026-12-13).
  moved = np.abs(results["jax"][0][:9] - qpos[:9])
  diff = np.abs(results["warp"][0][:9] - results["jax"][0][:9])
  assert np.all(diff <= 0.05 * moved + 2e-4), (diff, moved)
  # Cubes rest on the floor in both (box-plane contacts).
  np.testing.assert_allclose(results["warp"][1], results["jax"][1], atol=1e-3)
  assert np.abs(results["jax"][0][:7] - qpos[:7]).max() > 0.01     # the arm really moved
