"""MJCF of the MIP generated from :class:`~mipctl.Params` (see :mod:`mipctl.mujoco`)."""

from __future__ import annotations

import math
from typing import Any

from ..params import Params
from ..errors import MjcfError

__all__ = ["mjcf", "DEFAULTS", "MjcfError"]


#: engine settings of the default plant (chosen in ``docs/validation.md``)
DEFAULTS: dict[str, Any] = {
    "timestep": 5e-4,
    "integrator": "RK4",
    "friction": 2.0,
    "wheel_geom": "sphere",
    "cone": "elliptic",
    "impratio": 100.0,
    "noslip_iterations": 20,
    "solref": (0.001, 1.0),
    "solimp": (0.99, 0.999, 0.0005, 0.5, 2.0),
    "wheel_width": 0.03,
    "imu": None,  # (forward, lateral, height) of an IMU site on the chassis [m]: adds gyro + accelerometer
}


def _f(x: float) -> str:
    return repr(float(x))


def _settings(p: Params, settings: dict[str, Any]) -> dict[str, Any]:
    """:data:`DEFAULTS` overridden by ``settings``, each checked (and ``p``'s inertias)."""
    unknown = sorted(set(settings) - set(DEFAULTS))
    if unknown:
        raise MjcfError(f"setting {unknown[0]!r}: must be one of {sorted(DEFAULTS)}")
    s = {**DEFAULTS, **settings}
    if s["wheel_geom"] not in ("sphere", "cylinder"):
        raise MjcfError(f"wheel_geom {s['wheel_geom']!r}: must be 'sphere' or 'cylinder'")
    if not (s["friction"] > 0 and math.isfinite(s["friction"])):
        raise MjcfError(f"friction = {s['friction']!r}: must be finite and > 0")
    for body, (a, b_, c) in (("body", (p.I_x, p.I_y, p.I_z)), ("wheel", (p.I_wd, p.I_wa, p.I_wd))):
        if a + b_ < c or b_ + c < a or a + c < b_:
            raise MjcfError(f"{body} inertia {(a, b_, c)!r}: principal inertias of a rigid body must satisfy "
                             "the triangle inequality (each at most the sum of the other two)")
    return s


def _imu(imu) -> tuple[str, str]:
    """The IMU's site and its sensors (two empty strings without an IMU)."""
    if imu is None:
        return "", ""
    pos = tuple(float(v) for v in imu)
    if len(pos) != 3 or not all(math.isfinite(v) for v in pos):
        raise MjcfError(f"imu = {imu!r}: must be 3 finite numbers (forward, lateral, height)")
    return (f'<site name="imu" pos="{" ".join(_f(v) for v in pos)}" size="0.005"/>',
            '<sensor><gyro name="gyro" site="imu"/><accelerometer name="accel" site="imu"/></sensor>')


def _wheel(name: str, side: float, p: Params, s: dict[str, Any], contact: str) -> str:
    """The body of one wheel (``side`` −1: right, +1: left): its hinge, inertia, contact geom
    (a sphere or a cylinder), tyre and spoke."""
    R, w = p.R, float(s["wheel_width"])
    if s["wheel_geom"] == "sphere":
        coll = f'<geom name="{name}_contact" type="sphere" size="{_f(R)}" rgba="0 0 0 0" {contact}/>'
        vis = (f'<geom name="{name}_tyre" type="cylinder" size="{_f(R)} {_f(w / 2)}" zaxis="0 1 0" '
               f'contype="0" conaffinity="0" rgba="0.15 0.15 0.15 1"/>')
    else:
        coll = (f'<geom name="{name}_contact" type="cylinder" size="{_f(R)} {_f(w / 2)}" zaxis="0 1 0" '
                f'rgba="0.15 0.15 0.15 1" {contact}/>')
        vis = ""
    spoke = (f'<geom name="{name}_spoke" type="box" size="{_f(0.8 * R)} {_f(w / 2 + 0.002)} {_f(0.01)}" '
             f'contype="0" conaffinity="0" rgba="0.9 0.6 0.1 1"/>')
    return f"""
      <body name="{name}" pos="0 {_f(side * p.b)} 0">
        <joint name="{name}" type="hinge" axis="0 1 0" damping="0" armature="0"/>
        <inertial pos="0 0 0" mass="{_f(p.M_w)}" diaginertia="{_f(p.I_wd)} {_f(p.I_wa)} {_f(p.I_wd)}"/>
        {coll}
        {vis}
        {spoke}
      </body>"""


def mjcf(params: Params | None = None, **settings: Any) -> str:
    """MJCF text of the MIP built from ``params`` (Table 2 by default).

    ``settings`` override :data:`DEFAULTS` (timestep, integrator, friction, wheel_geom,
    cone, impratio, noslip_iterations, solref, solimp, wheel_width, imu).  ``imu=(x, y, z)``
    adds a site ``imu`` at that point of the chassis frame with a ``gyro`` and an
    ``accelerometer`` sensor (site axes = chassis axes; read by :meth:`MujocoPlant.imu`).
    """
    p = params if params is not None else Params.paper()
    s = _settings(p, settings)
    R, b = p.R, p.b
    imu_site, sensors = _imu(s["imu"])
    solref = " ".join(_f(v) for v in s["solref"])
    solimp = " ".join(_f(v) for v in s["solimp"])
    mu = _f(s["friction"])
    contact = f'condim="3" friction="{mu} 0 0" solref="{solref}" solimp="{solimp}"'
    # chassis drawn as a box from the axle up to twice the COM height
    h = max(2.0 * p.c_z, 0.05)
    box = f'size="{_f(0.04)} {_f(0.8 * b)} {_f(h / 2)}" pos="0 0 {_f(h / 2)}"'
    nose = (f'<geom name="nose" type="box" size="0.03 0.01 0.01" pos="0.07 0 {_f(h)}" contype="0" conaffinity="0" '
            'rgba="1 0.2 0.2 1"/>')

    return f"""<mujoco model="mipctl_mip">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="{_f(s['timestep'])}" integrator="{s['integrator']}" gravity="0 0 {_f(-p.g)}"
          cone="{s['cone']}" impratio="{_f(s['impratio'])}" noslip_iterations="{int(s['noslip_iterations'])}"/>
  <visual><global offwidth="1280" offheight="720"/></visual>
  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.85 0.85 0.85" rgb2="0.7 0.7 0.7" width="512" height="512"/>
    <material name="grid" texture="grid" texrepeat="1 1" texuniform="true"/>
  </asset>
  <worldbody>
    <light pos="0 0 6" dir="0 0 -1" directional="true"/>
    <geom name="floor" type="plane" size="0 0 0.05" material="grid" {contact}/>
    <body name="chassis" pos="0 0 {_f(R)}">
      <freejoint name="root"/>
      <inertial pos="0 0 {_f(p.c_z)}" mass="{_f(p.M_b)}" diaginertia="{_f(p.I_x)} {_f(p.I_y)} {_f(p.I_z)}"/>
      <geom name="body" type="box" {box} contype="0" conaffinity="0" rgba="0.2 0.4 0.8 1"/>
      <geom name="com" type="sphere" size="0.015" pos="0 0 {_f(p.c_z)}" contype="0" conaffinity="0" rgba="1 0.2 0.2 1"/>
      {nose}
      {imu_site}
      {_wheel("wheel_r", -1.0, p, s, contact)}
      {_wheel("wheel_l", 1.0, p, s, contact)}
    </body>
  </worldbody>
  <actuator>
    <motor name="tau_r" joint="wheel_r" gear="1"/>
    <motor name="tau_l" joint="wheel_l" gear="1"/>
  </actuator>
  {sensors}
</mujoco>
"""
