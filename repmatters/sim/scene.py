"""The Sawyer basket cell, built in code as an MJCF string (no assets, no meshes).

Geometry and dynamics follow ../shared/reference/FACTS.md §1-§4:
- Rethink Sawyer: 7 hinges about local z, link frames / ranges / masses / inertias of the
  menagerie model, capsule geoms (visual only: arm links do not collide, as in MuJoCo
  Playground), position servos on an integrated velocity command (kp 500, kv 50, torque limits),
  gravity compensation, armature 1, damping 0.1.
- A Robotiq-2F-85-like gripper: two slide fingers of 0..42.5 mm each (85 mm stroke), one position
  servo per finger on the same target, box pads, a hand capsule, wrist force-torque sensor.
- A 20 x 20 cm basket at (0.6, 0, 0.0498): visual boxes; collisions use five invisible planes
  (floor and four inward-facing walls, geom group 3) because plane-box contacts are far cheaper in
  MJX than box-box.
- Three 5 cm cubes `green`, `yellow`, `blue` (free joints), a `pinch` site at the TCP, cameras
  `front_left`, `front_right`, `back_left`, two lights and materials.

Collision filtering (contype / conaffinity bits): cubes 3/1, floor plane 0/1, wall planes 0/2,
gripper (pads and hand) 1/0. So cube-cube, cube-floor, cube-wall, cube-gripper and gripper-floor
pairs collide; nothing else. The wall planes are infinite, so the gripper does not collide with them
(it would be stopped far above the 8 cm walls); the controller's virtual walls keep it inside.
"""

import functools

import mujoco
import numpy as np

A = 0.707107

# Rethink Sawyer (FACTS §1): name, pos in parent, quat in parent, range, mass, diag inertia,
# collision capsule fromto (link frame), radius.
SAWYER_LINKS = (
    ("l0", (0, 0, 0.08), (1, 0, 0, 0), (-3.0503, 3.0503), 5.3213, (0.06516, 0.05110, 0.01862),
     (0, 0, 0.02, 0, 0, 0.25), 0.08),
    ("l1", (0.081, 0.05, 0.237), (0.5, -0.5, 0.5, 0.5), (-3.8095, 2.2736), 4.505,
     (0.02243, 0.02216, 0.00971), (0, 0, 0.03, 0, 0, 0.13), 0.074),
    ("l2", (0, -0.14, 0.1425), (A, A, 0, 0), (-3.0426, 3.0426), 1.745, (0.02579, 0.02551, 0.00293),
     (0, 0, 0.02, 0, 0, 0.26), 0.07),
    ("l3", (0, -0.042, 0.26), (A, -A, 0, 0), (-3.0439, 3.0439), 2.5097,
     (0.01024, 0.00970, 0.00370), (0, 0, -0.14, 0, 0, -0.02), 0.06),
    ("l4", (0, -0.125, -0.1265), (A, A, 0, 0), (-2.9761, 2.9761), 1.1136,
     (0.01366, 0.01355, 0.00127), (0, 0, 0.03, 0, 0, 0.28), 0.06),
    ("l5", (0, 0.031, 0.275), (A, -A, 0, 0), (-2.9761, 2.9761), 1.5625,
     (0.00474, 0.00423, 0.00191), (0, 0, 0.04, 0, 0, 0.08), 0.07),
    ("l6", (0, -0.11, 0.1053), (0.0616248, 0.06163, -0.704416, 0.704416), (-4.7124, 4.7124),
     0.3292, (3.6e-4, 3.1e-4, 2.2e-4), (0, -0.005, -0.002, 0, 0.035, -0.002), 0.05),
)
JOINT_NAMES = tuple("j%d" % i for i in range(7))
VELOCITY_LIMITS = np.array([1.74, 1.328, 1.957, 1.957, 3.485, 3.485, 4.545], np.float32)
TORQUE_LIMITS = np.array([80, 80, 40, 40, 9, 9, 9], np.float32)
ARM_KP, ARM_KV = 500.0, 50.0

# Start configuration: pinch at (0.6, 0, 0.25), tool pointing down (FACTS §1).
HOME_QPOS = np.array([0.2707, -0.784, -0.9856, 1.4237, 0.6635, 1.2839, 0.9765], np.float32)
NULLSPACE_QPOS = np.array([0, -0.5186, -0.5294, 1.2209, 0.4086, 1.0783, 0], np.float32)

# Gripper (FACTS §2).
PINCH_OFFSET = 0.2012            # hand frame z of the pinch point
FINGER_STROKE = 0.0425           # per finger, 85 mm in all
PAD_HALF = (0.011, 0.004, 0.019)  # pad box half sizes (x along tool x, y thickness, z along tool)
FINGER_KP, FINGER_KV, FINGER_FORCE = 400.0, 8.0, 40.0
TICKS_MAX = 255.0

# Basket and cubes (FACTS §3).
BASKET_CENTER = np.array([0.6, 0.0, 0.0498], np.float32)
BASKET_HALF = 0.1                # 20 x 20 cm inside
BASKET_WALL_HEIGHT = 0.035   # low rim: cubes (5 cm) stay visible from the cameras
CUBE_HALF = 0.025
CUBE_MASS = 0.1
# Friction-to-normal impedance ratio of the contacts. MuJoCo's soft friction lets a held cube creep
# down between the pads at a speed that falls with impratio: the lift expert's cube slips
# 1.96 mm/s at 1 (MuJoCo's default: it falls out after about 20 s held) and 0.30 at 10 (CPU,
# impl=jax, 4 envs, 2026-12-13); 30 and 100 gave NaN physics with the pyramidal cone and 5
# solver iterations. The env pairs it with up to 20 solver iterations (at 5 a grasp chatters
# while the arm lifts fast). See BUILD_NOTES.md "Grasp slip".
IMPRATIO = 10.0
CUBE_NAMES = ("green", "yellow", "blue")
CUBE_RGBA = {"green": (0.1, 0.75, 0.15, 1), "yellow": (0.95, 0.8, 0.05, 1),
             "blue": (0.1, 0.3, 0.9, 1)}
CUBE_REST_Z = float(BASKET_CENTER[2] + CUBE_HALF)

# Cameras (FACTS §3). rgb_stacking gives them relative to the basket-level reference frame, which
# is the base frame raised by the basket height 0.0498: with that offset the two front cameras'
# optical axes meet the basket floor at (0.625, +-0.035), as FACTS says (checked in tests).
_CAM_Z = 0.0498
CAMERAS = (
    ("front_left", (0.970, -0.375, 0.235 + _CAM_Z), (0.7815, 0.4900, 0.2050, 0.3272), 35),
    ("front_right", (0.970, 0.375, 0.235 + _CAM_Z), (0.3272, 0.2050, 0.4900, 0.7815), 35),
    ("back_left", (0.060, -0.260, 0.390 + _CAM_Z), (0.754, 0.373, -0.250, -0.480), 30),
)
CAMERA_NAMES = tuple(c[0] for c in CAMERAS)


def _v(x) -> str:
  return " ".join("%.6g" % float(v) for v in x)


def _arm_xml() -> str:
  """Nested bodies l0..l6 and the hand with the gripper."""
  close = []
  parts = ['<body name="base" pos="0 0 0">',
           '<inertial pos="0 0 0.05" mass="2.0687" diaginertia="0.0068 0.0068 0.0074"/>',
           '<geom name="base_vis" type="capsule" fromto="0 0 0 0 0 0.08" size="0.09" '
           'class="arm_vis"/>']
  close.append("</body>")
  for i, (name, pos, quat, rng, mass, inertia, fromto, radius) in enumerate(SAWYER_LINKS):
    com = 0.5 * (np.array(fromto[:3]) + np.array(fromto[3:]))
    parts.append('<body name="%s" pos="%s" quat="%s" gravcomp="1">' % (name, _v(pos), _v(quat)))
    parts.append('<inertial pos="%s" mass="%g" diaginertia="%s"/>' % (_v(com), mass, _v(inertia)))
    parts.append('<joint name="j%d" class="arm" range="%g %g"/>' % (i, rng[0], rng[1]))
    parts.append('<geom name="%s_vis" type="capsule" fromto="%s" size="%g" class="arm_vis"/>'
                 % (name, _v(fromto), radius))
    close.append("</body>")
  # Hand (flange), wrist F/T site, gripper body, fingers.
  px, py, pz = PAD_HALF
  parts.append('<body name="hand" pos="0 0 0.0245" quat="%s" gravcomp="1">' % _v((A, 0, 0, A)))
  parts.append('<inertial pos="0 0 0.08" mass="0.9" diaginertia="0.003 0.003 0.0015"/>')
  parts.append('<site name="ft_site" pos="0 0 0" size="0.01" group="4"/>')
  parts.append('<geom name="hand_col" type="capsule" fromto="0 0 0.01 0 0 0.12" size="0.04" '
               'class="gripper" rgba="0.15 0.15 0.15 1"/>')
  parts.append('<geom name="palm_vis" type="box" pos="0 0 0.145" size="0.012 0.055 0.012" '
               'class="grip_vis"/>')
  parts.append('<site name="pinch" pos="0 0 %g" size="0.005" rgba="1 0 0 1" group="4"/>'
               % PINCH_OFFSET)
  for side, sign in (("left", 1.0), ("right", -1.0)):
    y0 = sign * (FINGER_STROKE + py)
    parts.append('<body name="%s_finger" pos="0 0 %g" gravcomp="1">' % (side, PINCH_OFFSET))
    parts.append('<inertial pos="0 %g 0" mass="0.05" diaginertia="1e-5 1e-5 1e-5"/>' % y0)
    parts.append('<joint name="%s_finger" type="slide" axis="0 %g 0" range="0 %g" '
                 'class="finger"/>' % (side, -sign, FINGER_STROKE))
    parts.append('<geom name="%s_pad" type="box" pos="0 %g 0" size="%g %g %g" class="pad"/>'
                 % (side, y0, px, py, pz))
    parts.append('<geom name="%s_link_vis" type="box" pos="0 %g -0.036" size="0.009 0.005 0.02" '
                 'class="grip_vis"/>' % (side, y0 + sign * 0.002))
    parts.append("</body>")
  parts.append("</body>")  # hand
  return "\n".join(parts + close[::-1])


def _basket_xml() -> str:
  cx, cy, cz = (float(v) for v in BASKET_CENTER)
  h, t, wh = BASKET_HALF, 0.01, BASKET_WALL_HEIGHT
  out = ['<geom name="basket_bottom_vis" type="box" pos="%g %g %g" size="%g %g %g" '
         'class="basket_vis"/>' % (cx, cy, cz / 2, h + t, h + t, cz / 2)]
  walls = (("wall_xlo", (cx - h - t / 2, cy), (t / 2, h + t)),
           ("wall_xhi", (cx + h + t / 2, cy), (t / 2, h + t)),
           ("wall_ylo", (cx, cy - h - t / 2), (h, t / 2)),
           ("wall_yhi", (cx, cy + h + t / 2), (h, t / 2)))
  for name, (x, y), (sx, sy) in walls:
    out.append('<geom name="%s_vis" type="box" pos="%g %g %g" size="%g %g %g" class="basket_vis"/>'
               % (name, x, y, cz + wh / 2, sx, sy, wh / 2))
  # Collision planes (invisible): floor plus four walls with inward normals.
  out.append('<geom name="floor_col" type="plane" pos="%g %g %g" size="%g %g 0.01" '
             'class="static_col"/>' % (cx, cy, cz, h, h))
  planes = (("xlo", (cx - h, cy), (1, 0, 0)), ("xhi", (cx + h, cy), (-1, 0, 0)),
            ("ylo", (cx, cy - h), (0, 1, 0)), ("yhi", (cx, cy + h), (0, -1, 0)))
  for name, (x, y), n in planes:
    out.append('<geom name="wall_%s_col" type="plane" pos="%g %g %g" zaxis="%s" size="%g %g 0.01" '
               'class="wall_col"/>' % (name, x, y, cz + wh / 2, _v(n), h, wh / 2))
  return "\n".join(out)


def _cubes_xml() -> str:
  out = []
  for i, name in enumerate(CUBE_NAMES):
    x = float(BASKET_CENTER[0]) - 0.06 + 0.06 * i
    out.append('<body name="%s" pos="%g 0 %g">' % (name, x, CUBE_REST_Z))
    out.append('<freejoint name="%s_joint"/>' % name)
    out.append('<geom name="%s_geom" type="box" size="%g %g %g" mass="%g" rgba="%s" class="cube"/>'
               % (name, CUBE_HALF, CUBE_HALF, CUBE_HALF, CUBE_MASS, _v(CUBE_RGBA[name])))
    out.append("</body>")
  return "\n".join(out)


def scene_xml(timestep: float = 0.005, iterations: int = 5, ls_iterations: int = 8,
              impratio: float = IMPRATIO) -> str:
  """The MJCF text of the basket cell."""
  cams = "\n".join('<camera name="%s" pos="%s" quat="%s" fovy="%g"/>' % (n, _v(p), _v(q), f)
                   for n, p, q, f in CAMERAS)
  actuators = "\n".join(
      '<general name="a_j%d" joint="j%d" gainprm="%g" biasprm="0 %g %g" biastype="affine" '
      'forcerange="%g %g" forcelimited="true" ctrlrange="-6.3 6.3" ctrllimited="false"/>'
      % (i, i, ARM_KP, -ARM_KP, -ARM_KV, -TORQUE_LIMITS[i], TORQUE_LIMITS[i]) for i in range(7))
  actuators += "\n" + "\n".join(
      '<general name="a_%s_finger" joint="%s_finger" gainprm="%g" biasprm="0 %g %g" '
      'biastype="affine" forcerange="%g %g" forcelimited="true"/>'
      % (s, s, FINGER_KP, -FINGER_KP, -FINGER_KV, -FINGER_FORCE, FINGER_FORCE)
      for s in ("left", "right"))
  return f"""
<mujoco model="sawyer_basket">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="{timestep}" integrator="implicitfast" iterations="{iterations}"
          ls_iterations="{ls_iterations}" cone="pyramidal" impratio="{impratio:g}"
          solver="Newton">
    <flag eulerdamp="disable"/>
  </option>
  <visual><headlight ambient="0.3 0.3 0.3" diffuse="0.4 0.4 0.4"/><global offwidth="640" offheight="480"/></visual>
  <asset>
    <material name="table_mat" rgba="0.55 0.5 0.45 1"/>
    <material name="basket_mat" rgba="0.55 0.56 0.6 1"/>
    <material name="arm_mat" rgba="0.75 0.12 0.1 1"/>
    <material name="grip_mat" rgba="0.2 0.2 0.22 1"/>
  </asset>
  <default>
    <geom contype="0" conaffinity="0" group="0"/>
    <default class="arm"><joint type="hinge" axis="0 0 1" armature="1" damping="0.1"/></default>
    <default class="finger"><joint armature="0.01" damping="2"/></default>
    <default class="arm_vis"><geom material="arm_mat"/></default>
    <default class="grip_vis"><geom material="grip_mat"/></default>
    <default class="basket_vis"><geom material="basket_mat"/></default>
    <default class="gripper"><geom contype="1" conaffinity="0" friction="1 0.005 0.0001"/></default>
    <default class="pad"><geom contype="1" conaffinity="0" friction="1 0.005 0.0001"
      solref="0.01 1" material="grip_mat" mass="0.01"/></default>
    <default class="cube"><geom contype="3" conaffinity="1" friction="1 0.005 0.0001"/></default>
    <default class="static_col"><geom contype="0" conaffinity="1" group="3" rgba="0 0 0 0"
      friction="1 0.005 0.0001"/></default>
    <default class="wall_col"><geom contype="0" conaffinity="2" group="3" rgba="0 0 0 0"
      friction="1 0.005 0.0001"/></default>
  </default>
  <worldbody>
    <light name="key" pos="0.9 -0.5 1.6" dir="-0.3 0.3 -1" directional="false" diffuse="0.6 0.6 0.6"
      ambient="0.2 0.2 0.2" castshadow="true"/>
    <light name="fill" pos="0.2 0.6 1.4" dir="0.2 -0.3 -1" directional="true" diffuse="0.3 0.3 0.3"
      castshadow="false"/>
    <geom name="table" type="plane" size="1.5 1.5 0.05" material="table_mat"/>
    {cams}
    {_basket_xml()}
    {_arm_xml()}
    {_cubes_xml()}
  </worldbody>
  <actuator>
    {actuators}
  </actuator>
  <sensor>
    <force name="wrist_force" site="ft_site"/>
    <torque name="wrist_torque" site="ft_site"/>
  </sensor>
</mujoco>
"""


@functools.lru_cache(maxsize=8)
def _cached_model(timestep: float, iterations: int, ls_iterations: int,
                  impratio: float) -> mujoco.MjModel:
  return mujoco.MjModel.from_xml_string(scene_xml(timestep, iterations, ls_iterations, impratio))


def build_mj_model(timestep: float = 0.005, iterations: int = 5, ls_iterations: int = 8,
                   impratio: float = IMPRATIO) -> mujoco.MjModel:
  """A fresh copy of the compiled basket-cell model."""
  return _copy(_cached_model(timestep, iterations, ls_iterations, float(impratio)))


def _copy(m: mujoco.MjModel) -> mujoco.MjModel:
  import copy
  return copy.deepcopy(m)


class SceneIds:
  """Ids of the named parts of the model (all Python ints / numpy arrays: static under jit)."""

  def __init__(self, m: mujoco.MjModel):
    name = lambda t, n: mujoco.mj_name2id(m, t, n)
    self.arm_qpos = np.array([m.jnt_qposadr[name(mujoco.mjtObj.mjOBJ_JOINT, j)]
                              for j in JOINT_NAMES])
    self.arm_dof = np.array([m.jnt_dofadr[name(mujoco.mjtObj.mjOBJ_JOINT, j)] for j in JOINT_NAMES])
    self.finger_qpos = np.array([m.jnt_qposadr[name(mujoco.mjtObj.mjOBJ_JOINT, f)]
                                 for f in ("left_finger", "right_finger")])
    self.finger_dof = np.array([m.jnt_dofadr[name(mujoco.mjtObj.mjOBJ_JOINT, f)]
                                for f in ("left_finger", "right_finger")])
    self.cube_body = np.array([name(mujoco.mjtObj.mjOBJ_BODY, c) for c in CUBE_NAMES])
    self.cube_qpos = np.array([m.jnt_qposadr[name(mujoco.mjtObj.mjOBJ_JOINT, c + "_joint")]
                               for c in CUBE_NAMES])
    self.cube_dof = np.array([m.jnt_dofadr[name(mujoco.mjtObj.mjOBJ_JOINT, c + "_joint")]
                              for c in CUBE_NAMES])
    self.cube_geom = np.array([name(mujoco.mjtObj.mjOBJ_GEOM, c + "_geom") for c in CUBE_NAMES])
    self.pad_geom = np.array([name(mujoco.mjtObj.mjOBJ_GEOM, p) for p in ("left_pad", "right_pad")])
    self.pinch_site = name(mujoco.mjtObj.mjOBJ_SITE, "pinch")
    self.hand_body = name(mujoco.mjtObj.mjOBJ_BODY, "hand")
    self.arm_joint = np.array([name(mujoco.mjtObj.mjOBJ_JOINT, j) for j in JOINT_NAMES])
    self.arm_range = m.jnt_range[self.arm_joint].astype(np.float32)
    self.camera = {c: name(mujoco.mjtObj.mjOBJ_CAMERA, c) for c in CAMERA_NAMES}
    sens = lambda n: (m.sensor_adr[name(mujoco.mjtObj.mjOBJ_SENSOR, n)])
    self.force_adr = int(sens("wrist_force"))
    self.torque_adr = int(sens("wrist_torque"))


class SceneRanges:
  """Arm joint ranges as float32 arrays (static)."""
  lo = np.array([l[3][0] for l in SAWYER_LINKS], np.float32)
  hi = np.array([l[3][1] for l in SAWYER_LINKS], np.float32)
