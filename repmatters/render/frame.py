"""The renderer's output pytree, and the poses it reads."""

import jax
from flax import struct
from mujoco import mjx


@struct.dataclass
class Frame:
  """One env's images from C cameras (vmap adds leading batch axes).

  rgb:          uint8[C, H, W, 3].
  depth:        float32[C, H, W] distance along the pixel ray in metres, 0 where the
                ray hits nothing.
  segmentation: int32[C, H, W] MuJoCo geom id of the visible surface, -1 for background.
  """
  rgb: jax.Array
  depth: jax.Array
  segmentation: jax.Array


@struct.dataclass
class Poses:
  """The part of an mjx.Data a renderer reads (world frame; vmap adds batch axes).

  Renderers accept it in place of a Data: it is small, and unlike MJX-Warp Data (whose
  contact arrays are shared by all worlds) it can be reshaped into chunks of envs.
  """
  geom_xpos: jax.Array    # f[G, 3]
  geom_xmat: jax.Array    # f[G, 3, 3]
  cam_xpos: jax.Array     # f[ncam, 3]
  cam_xmat: jax.Array     # f[ncam, 3, 3]
  xpos: jax.Array         # f[nbody, 3] (light poses)
  xmat: jax.Array         # f[nbody, 3, 3]
  subtree_com: jax.Array  # f[nbody, 3]

  @classmethod
  def from_data(cls, data) -> "Poses":
    return cls(geom_xpos=data.geom_xpos, geom_xmat=data.geom_xmat, cam_xpos=data.cam_xpos,
               cam_xmat=data.cam_xmat, xpos=data.xpos, xmat=data.xmat,
               subtree_com=data.subtree_com)


def posed_data(model, qpos: jax.Array):
  """qpos f32[nq] -> mjx.Data of a JAX-MJX `model` with the body, geom, site, camera and light
  poses of that qpos (kinematics only, no dynamics): what renderers and rewards read of a
  stored state."""
  d = mjx.make_data(model, impl="jax").replace(qpos=qpos)
  return mjx.camlight(model, mjx.com_pos(model, mjx.kinematics(model, d)))
