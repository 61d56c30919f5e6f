"""Batched camera rendering for MJX: RGB, depth and segmentation, jit/vmap-able.

    renderer = render.make_renderer(mj_model, cameras=("front_left",), height=64, width=64)
    frame = renderer(mjx_model, data)          # one env; jax.vmap over envs
    frame, data = renderer.render(mjx_model, data)   # carries the Data forward (Warp)

Backends: "jax" (a pure-JAX ray caster, any device, the reference) and "warp"
(MuJoCo Warp's batch renderer through `mjx.render`, CUDA GPUs and slow on CPU).
"""

from repmatters.render.frame import Frame
from repmatters.render.frame import Poses
from repmatters.render.frame import posed_data
from repmatters.render.jax_backend import JaxRenderer
from repmatters.render.renderer import make_renderer
from repmatters.render.renderer import warp_available

__all__ = ["Frame", "Poses", "JaxRenderer", "make_renderer", "posed_data", "warp_available"]
