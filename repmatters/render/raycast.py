"""Dense ray casting against MJX primitive geoms (plane, sphere, capsule, ellipsoid, box).

Every geom is moved into each camera's frame once per camera (`camera_frames`); a pixel
ray is then (origin 0, unit direction d) and meets geom g at the smallest t >= 0 of the
geom-local ray (p_g, R_g^T d), where p_g = -R_g^T c_g is one point per geom and camera.
All per-pixel math is elementwise on broadcast arrays (no matmuls, no per-ray loops) so
XLA fuses the whole cast into a few kernels. Vectors in the hot code are tuples (x, y, z)
of arrays. A miss is t = inf. The intersection rules follow MuJoCo's `mj_ray`: planes
are hit from their +z side only (bounded by size[0:2] when those are > 0), and a ray
starting inside a sphere, ellipsoid or box hits its far side (a ray starting inside a
capsule is not handled: cameras and shadow-ray origins are outside every geom).
Transparency other than alpha == 0 is ignored: such geoms are opaque here.
"""

import dataclasses
from typing import Dict, Sequence, Tuple

from flax import struct
import jax
from jax import lax
import jax.numpy as jnp
import mujoco
import numpy as np

PLANE = int(mujoco.mjtGeom.mjGEOM_PLANE)
SPHERE = int(mujoco.mjtGeom.mjGEOM_SPHERE)
CAPSULE = int(mujoco.mjtGeom.mjGEOM_CAPSULE)
ELLIPSOID = int(mujoco.mjtGeom.mjGEOM_ELLIPSOID)
BOX = int(mujoco.mjtGeom.mjGEOM_BOX)
SUPPORTED_TYPES = (PLANE, SPHERE, CAPSULE, ELLIPSOID, BOX)
MINVAL = 1e-15  # mujoco.mjMINVAL
DEFAULT_GEOMGROUP = (1, 1, 1, 0, 0, 0)  # mjvOption default: groups 0-2 visible

Vec = Tuple[jax.Array, jax.Array, jax.Array]
HIGHEST = lax.Precision.HIGHEST  # f32 matmuls on GPU default to TF32 (~1e-3 rel. error)


@dataclasses.dataclass(frozen=True)
class GeomSet:
  """Static description of the geoms a renderer sees.

  ids:      int[Gv] MuJoCo geom ids, ascending (the segmentation labels).
  types:    int[Gv] mjtGeom of each.
  bounded:  bool[Gv] plane limited along x or y (size[0] > 0 or size[1] > 0).
  by_type:  mjtGeom -> int[Gt] positions into `ids` of the geoms of that type.
  """
  ids: np.ndarray
  types: np.ndarray
  bounded: np.ndarray
  by_type: Dict[int, np.ndarray]

  @property
  def size(self) -> int:
    return int(self.ids.size)


def geom_rgba(mj_model: mujoco.MjModel, geom_rgba_arr, mat_rgba_arr, xnp=np):
  """Colour of each geom as MuJoCo draws it: its material's unless its rgba is set.

  Args:
    mj_model: model (for the static geom_matid).
    geom_rgba_arr: f[G, 4].
    mat_rgba_arr: f[M, 4].
    xnp: np or jnp.

  Returns:
    f[G, 4].
  """
  matid = np.asarray(mj_model.geom_matid)
  if mj_model.nmat == 0:
    return geom_rgba_arr
  default = np.all(np.asarray(mj_model.geom_rgba) == np.float32([0.5, 0.5, 0.5, 1.0]), axis=-1)
  use_mat = (matid >= 0) & default  # static [G]
  mat = mat_rgba_arr[np.clip(matid, 0, None)]
  return xnp.where(use_mat[:, None], mat, geom_rgba_arr)


def visible_geoms(mj_model: mujoco.MjModel,
                  geomgroup: Sequence[int] = DEFAULT_GEOMGROUP) -> GeomSet:
  """Geoms in a visible group whose (material) alpha is nonzero, as mj_ray picks them."""
  group_ok = np.asarray(geomgroup, dtype=bool)[np.clip(mj_model.geom_group, 0, 5)]
  rgba = np.asarray(mj_model.geom_rgba)
  if mj_model.nmat:
    mat_alpha = np.asarray(mj_model.mat_rgba)[np.clip(mj_model.geom_matid, 0, None), 3]
    alpha = np.where(mj_model.geom_matid >= 0, mat_alpha, rgba[:, 3])
  else:
    alpha = rgba[:, 3]
  keep = group_ok & (alpha != 0)
  ids = np.nonzero(keep)[0].astype(np.int32)
  types = np.asarray(mj_model.geom_type)[ids].astype(np.int32)
  bad = [int(i) for i, t in zip(ids, types) if t not in SUPPORTED_TYPES]
  if bad:
    names = [mujoco.mj_id2name(mj_model, mujoco.mjtObj.mjOBJ_GEOM, i) or str(i) for i in bad]
    raise ValueError(f"renderer supports plane/sphere/capsule/ellipsoid/box geoms only; "
                     f"visible geoms of other types: {names} (hide them with a geom group)")
  size = np.asarray(mj_model.geom_size)[ids]
  bounded = (types == PLANE) & ((size[:, 0] > 0) | (size[:, 1] > 0))
  by_type = {t: np.nonzero(types == t)[0].astype(np.int32) for t in SUPPORTED_TYPES
             if np.any(types == t)}
  return GeomSet(ids=ids, types=types, bounded=bounded, by_type=by_type)


def camera_frames(cam_pos, cam_mat, geom_pos, geom_mat):
  """Geom poses in camera frames.

  Args:
    cam_pos: f[C, 3]; cam_mat: f[C, 3, 3] camera-to-world rotations.
    geom_pos: f[G, 3]; geom_mat: f[G, 3, 3] geom-to-world rotations.

  Returns:
    rot f[C, G, 3, 3] geom-to-camera rotations, pos f[C, G, 3] geom centres in camera frames.
  """
  rot = jnp.einsum("cji,gjk->cgik", cam_mat, geom_mat, precision=HIGHEST)
  pos = jnp.einsum("cji,cgj->cgi", cam_mat, geom_pos[None] - cam_pos[:, None],
                   precision=HIGHEST)
  return rot, pos


# ---------------------------------------------------------------------------- vector helpers


def _dot(a: Vec, b: Vec):
  return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _cross(a: Vec, b: Vec) -> Vec:
  return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _rot_t(rot, v: Vec) -> Vec:
  """R^T v with rot f[..., 3, 3] and v a tuple; elementwise (no dot_general)."""
  return tuple(rot[..., 0, i] * v[0] + rot[..., 1, i] * v[1] + rot[..., 2, i] * v[2]
               for i in range(3))


def _rot(rot, v: Vec) -> Vec:
  """R v, elementwise."""
  return tuple(rot[..., i, 0] * v[0] + rot[..., i, 1] * v[1] + rot[..., i, 2] * v[2]
               for i in range(3))


def _unstack(x) -> Vec:
  return (x[..., 0], x[..., 1], x[..., 2])


# ------------------------------------------------------------------------ ray-geom distances
# Each takes size components (broadcastable), the local ray origin p and local unit
# direction v, and returns t (inf for a miss).


def hit_plane(size: Vec, p: Vec, v: Vec, bounded: bool):
  t = -p[2] / v[2]
  ok = (v[2] <= -MINVAL) & (t >= 0)
  if bounded:  # a size of 0 leaves that axis unbounded
    for i in range(2):
      ok &= (size[i] <= 0) | (jnp.abs(p[i] + t * v[i]) <= size[i])
  return jnp.where(ok, t, jnp.inf)


def hit_sphere(size: Vec, p: Vec, v: Vec):
  r = size[0]
  b = _dot(p, v)
  k = _cross(p, v)
  disc = r * r - _dot(k, k)  # = b^2 - (|p|^2 - r^2), without the cancellation
  sq = jnp.sqrt(jnp.maximum(disc, 0.0))
  t0, t1 = -b - sq, -b + sq
  t = jnp.where(t0 >= 0, t0, t1)
  return jnp.where((disc >= MINVAL) & (t >= 0), t, jnp.inf)


def hit_ellipsoid(size: Vec, p: Vec, v: Vec):
  ps = (p[0] / size[0], p[1] / size[1], p[2] / size[2])
  vs = (v[0] / size[0], v[1] / size[1], v[2] / size[2])
  a = _dot(vs, vs)
  b = _dot(ps, vs)
  k = _cross(ps, vs)
  disc = a - _dot(k, k)  # = b^2 - a (|ps|^2 - 1)
  sq = jnp.sqrt(jnp.maximum(disc, 0.0))
  t0, t1 = (-b - sq) / a, (-b + sq) / a
  t = jnp.where(t0 >= 0, t0, t1)
  return jnp.where((disc >= MINVAL) & (t >= 0), t, jnp.inf)


def hit_capsule(size: Vec, p: Vec, v: Vec):
  """Capsule of radius size[0], half-length size[1] along local z (origin outside it)."""
  r, h = size[0], size[1]
  r2 = r * r
  # side: (px + t vx)^2 + (py + t vy)^2 = r^2, with |pz + t vz| <= h
  a = v[0] * v[0] + v[1] * v[1]
  b = p[0] * v[0] + p[1] * v[1]
  kz = p[0] * v[1] - p[1] * v[0]
  disc = a * r2 - kz * kz
  t = (-b - jnp.sqrt(jnp.maximum(disc, 0.0))) / a
  ok = (disc >= MINVAL) & (t >= 0) & (jnp.abs(p[2] + t * v[2]) <= h)
  t = jnp.where(ok, t, jnp.inf)
  # caps: spheres at z = +-h, accepting only the outer half
  pv = _dot(p, v)
  kx = p[1] * v[2] - p[2] * v[1]
  ky = p[2] * v[0] - p[0] * v[2]
  for sgn in (1.0, -1.0):
    bc = pv - sgn * h * v[2]
    cx = kx + sgn * h * v[1]
    cy = ky - sgn * h * v[0]
    dc = r2 - (cx * cx + cy * cy + kz * kz)
    tc = -bc - jnp.sqrt(jnp.maximum(dc, 0.0))
    okc = (dc >= MINVAL) & (tc >= 0) & (sgn * (p[2] + tc * v[2]) >= h) & (tc < t)
    t = jnp.where(okc, tc, t)
  return t


def hit_box(size: Vec, p: Vec, v: Vec):
  tnear, tfar = None, None
  for i in range(3):
    inv = 1.0 / v[i]
    ta = (-size[i] - p[i]) * inv
    tb = (size[i] - p[i]) * inv
    lo, hi = jnp.minimum(ta, tb), jnp.maximum(ta, tb)
    tnear = lo if tnear is None else jnp.maximum(tnear, lo)
    tfar = hi if tfar is None else jnp.minimum(tfar, hi)
  t = jnp.where(tnear >= 0, tnear, tfar)
  return jnp.where((tnear <= tfar) & (tfar >= 0), t, jnp.inf)


_HIT = {SPHERE: hit_sphere, CAPSULE: hit_capsule, ELLIPSOID: hit_ellipsoid, BOX: hit_box}


def _hit(gtype: int, size: Vec, p: Vec, v: Vec, bounded: bool = False):
  if gtype == PLANE:
    return hit_plane(size, p, v, bounded)
  return _HIT[gtype](size, p, v)


# ------------------------------------------------------------------------------- the cast


@struct.dataclass
class Scene:
  """Visible geoms of one env in the frames of C cameras (a pytree).

  rot:  f[C, Gv, 3, 3] geom-to-camera rotations.
  pos:  f[C, Gv, 3] geom centres in camera frames.
  size: f[Gv, 3] geom sizes.
  """
  rot: jax.Array
  pos: jax.Array
  size: jax.Array


def _argmin_pair(t, k, axis):
  """(min t, its k) over `axis`, lowest k on ties (mj_ray's order)."""

  def pick(a, b):
    ta, ka = a
    tb, kb = b
    take_a = (ta < tb) | ((ta == tb) & (ka < kb))
    return jnp.where(take_a, ta, tb), jnp.where(take_a, ka, kb)

  big = jnp.iinfo(jnp.int32).max
  return lax.reduce((t, k), (jnp.array(jnp.inf, t.dtype), jnp.array(big, k.dtype)), pick,
                    (axis,))


def _group(scene: Scene, idx: np.ndarray):
  """Per-type slices with a pixel axis: rot [C,1,Gt,3,3], pos [C,1,Gt,3], size tuple [1,1,Gt]."""
  rot = scene.rot[:, None, idx]
  pos = scene.pos[:, None, idx]
  size = scene.size[idx]
  return rot, pos, _unstack(size[None, None])


def cast(geoms: GeomSet, scene: Scene, origin: Vec | None, direction: Vec,
         layout: str = "dense", any_within=None):
  """Nearest hit of camera-frame rays against every visible geom.

  Args:
    geoms: static geom set.
    scene: geoms in camera frames.
    origin: ray origins (tuple of f[C, P] or broadcastable), or None for the camera
      centre (primary rays: the local origin is then one point per geom and camera).
    direction: unit ray directions, tuple of f[C, P] (or broadcastable).
    layout: "dense" (geoms of a type stacked on a trailing axis and min-reduced) or
      "unrolled" (a Python loop over geoms keeping a running minimum).
    any_within: if given (f[C, P]), return only bool[C, P] "hit before this distance"
      (shadow rays).

  Returns:
    t f[C, P] (inf on a miss) and k int32[C, P] positions into geoms.ids (-1 on a miss),
    or the bool occlusion mask when any_within is given.
  """
  best_t, best_k = None, None

  def combine(t, k):
    nonlocal best_t, best_k
    if best_t is None:
      best_t, best_k = t, k
    else:
      better = t < best_t
      best_t = jnp.where(better, t, best_t)
      best_k = jnp.where(better, k, best_k)

  if layout == "dense":
    # Ties go to the lower geom id within a type and to the earlier type across
    # types (exact ties between types are measure-zero).
    for gtype, idx in geoms.by_type.items():
      rot, pos, size = _group(scene, idx)
      d = tuple(x[..., None] for x in direction)  # [C, P, 1]
      if origin is None:
        p = tuple(-x for x in _rot_t(rot, _unstack(pos)))  # [C, 1, Gt]
      else:
        o = tuple(x[..., None] for x in origin)
        p = _rot_t(rot, tuple(o[i] - pos[..., i] for i in range(3)))
      v = _rot_t(rot, d)  # [C, P, Gt]
      if gtype == PLANE:
        bnd = geoms.bounded[idx]
        t = hit_plane(size, p, v, bounded=False)
        if np.any(bnd):
          t = jnp.where(jnp.asarray(bnd), hit_plane(size, p, v, bounded=True), t)
      else:
        t = _HIT[gtype](size, p, v)
      if any_within is not None:
        occ = jnp.any(t < any_within[..., None], axis=-1)
        best_t = occ if best_t is None else (best_t | occ)
        continue
      k = jnp.broadcast_to(jnp.asarray(idx, jnp.int32), t.shape)
      t, k = _argmin_pair(t, k, axis=t.ndim - 1)
      combine(t, k)
  elif layout == "unrolled":
    for kk in range(geoms.size):
      gtype = int(geoms.types[kk])
      rot = scene.rot[:, kk][:, None]  # [C, 1, 3, 3]
      pos = _unstack(scene.pos[:, kk][:, None])  # [C, 1]
      size = _unstack(scene.size[kk])
      if origin is None:
        p = tuple(-x for x in _rot_t(rot, pos))
      else:
        p = _rot_t(rot, tuple(origin[i] - pos[i] for i in range(3)))
      v = _rot_t(rot, direction)
      t = _hit(gtype, size, p, v, bool(geoms.bounded[kk]))
      if any_within is not None:
        occ = t < any_within
        best_t = occ if best_t is None else (best_t | occ)
        continue
      combine(t, jnp.full(t.shape, kk, jnp.int32))
  else:
    raise ValueError(f"unknown layout {layout!r}")

  if any_within is not None:
    if best_t is None:
      return jnp.zeros(jnp.broadcast_shapes(*(x.shape for x in direction)), bool)
    return best_t
  if best_t is None:
    shape = jnp.broadcast_shapes(*(x.shape for x in direction))
    return jnp.full(shape, jnp.inf), jnp.full(shape, -1, jnp.int32)
  best_k = jnp.where(jnp.isfinite(best_t), best_k, -1)
  return best_t, best_k


def surface_normal(geoms: GeomSet, scene: Scene, t, k, direction: Vec) -> Vec:
  """Outward unit normal (camera frame) at the hit t along `direction` of geom k.

  Args:
    t: f[C, P] hit distances; k: int32[C, P] geom positions (-1 on a miss).
    direction: tuple of f[C, P] unit ray directions.

  Returns:
    Tuple of f[C, P] (garbage where k == -1).
  """
  kc = jnp.maximum(k, 0)
  rot = jnp.take_along_axis(scene.rot, kc[..., None, None], axis=1)  # [C, P, 3, 3]
  pos = jnp.take_along_axis(scene.pos, kc[..., None], axis=1)  # [C, P, 3]
  size = scene.size[kc]  # [C, P, 3]
  gtype = jnp.asarray(geoms.types)[kc]
  hit = tuple(t * direction[i] - pos[..., i] for i in range(3))
  q = _rot_t(rot, hit)  # local hit point
  s = _unstack(size)
  # per-type local normals (unnormalised)
  n_sph = q
  n_cap = (q[0], q[1], q[2] - jnp.clip(q[2], -s[1], s[1]))
  n_ell = tuple(q[i] / (s[i] * s[i]) for i in range(3))
  rel = [jnp.abs(q[i]) / s[i] for i in range(3)]
  ax0 = (rel[0] >= rel[1]) & (rel[0] >= rel[2])
  ax1 = ~ax0 & (rel[1] >= rel[2])
  ax2 = ~ax0 & ~ax1
  n_box = tuple(jnp.where(ax, jnp.sign(q[i]), 0.0) for i, ax in enumerate((ax0, ax1, ax2)))
  zero, one = jnp.zeros_like(t), jnp.ones_like(t)
  n_pla = (zero, zero, one)
  n = n_sph
  for code, cand in ((PLANE, n_pla), (CAPSULE, n_cap), (ELLIPSOID, n_ell), (BOX, n_box)):
    if code in geoms.by_type:
      n = tuple(jnp.where(gtype == code, cand[i], n[i]) for i in range(3))
  n = _rot(rot, n)
  inv = lax.rsqrt(jnp.maximum(_dot(n, n), 1e-30))
  return tuple(x * inv for x in n)
