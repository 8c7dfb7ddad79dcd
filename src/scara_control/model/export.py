"""Exporters of a :class:`~scara_control.model.params.Robot` to URDF and MJCF (MuJoCo) XML.

Both descriptions encode exactly the rigid-body model of
:class:`~scara_control.model.dynamics.RigidBodyDynamics`, so that Pinocchio and MuJoCo can be used
as independent cross-checks (``tests/test_crosscheck_pinocchio.py``,
``tests/test_crosscheck_mujoco.py``):

* a fixed base (``base_link`` in URDF, the world body in MJCF) and bodies ``link1`` .. ``link4``
  with joints ``q1``, ``q2``, ``d3``, ``q4``;
* ``q1`` at the base origin, ``q2`` at ``(a1, 0, 0)`` in link 1, ``d3`` at ``(a2, 0, 0)`` in
  link 2, ``q4`` at the origin of link 3 (on the quill axis); ``q1``, ``q2``, ``q4`` revolute
  about ``+z``, ``d3`` prismatic along ``(0, 0, -1)`` so that positive travel moves the quill
  **down** (tool at ``z = -d3``, as in :mod:`scara_control.model.kinematics`);
* centres of mass at ``(r1, 0, 0)`` in link 1, ``(r2, 0, 0)`` in link 2 and on the quill axis
  (the link origin) for links 3 and 4; link 3 does not rotate relative to link 2;
* a fixed ``tool`` frame (URDF link and fixed joint; MJCF site) at the origin of link 4, whose
  placement is ``robot.fk(q)``.

Inertia tensors. Every joint axis is vertical, so only the z-moment ``I_i`` about the centre of
mass enters the dynamics, and every angular velocity is along z. The exported tensors are
diagonal, ``Ixx = Iyy = Izz = I_i``: a physically valid tensor (it satisfies the triangle
inequality ``Ixx + Iyy >= Izz`` that MuJoCo's compiler checks) whose x and y moments have no
effect on the joint-space dynamics.

MJCF specifics (chosen so that an open-loop MuJoCo simulation is pure rigid-body dynamics,
``M(q) qdd + C(q, qd) qd + G(q) = tau``):

* ``<option timestep=... integrator=... gravity="0 0 -g">`` with contacts disabled
  (``<flag contact="disable"/>``); geoms are visual only (``contype = conaffinity = 0``);
* joint limits are **not** enforced (``limited="false"``; the range is written for reference
  only), and joint damping, armature, friction loss and stiffness are all zero;
* inertial properties are given by explicit ``<inertial>`` elements with
  ``inertiafromgeom="false"``, and every geom has ``mass="0"``, so geoms add no mass;
* one ``<motor>`` actuator per joint (gear 1, ``ctrllimited="false"``): ``ctrl`` is the joint
  torque (N m) or force (N, for ``d3``) ``tau`` itself.

URDF specifics: joint limits are ``robot.q_min`` / ``robot.q_max``; URDF also requires effort and
velocity limits, which have no counterpart in :class:`Robot` and are written as the large
placeholder ``1e6`` (N m or N, rad/s or m/s) so that no consumer clips anything.

Numbers are written with ``repr`` (shortest round-trip) precision, so the engines read exactly
the float64 parameters of the :class:`Robot`. A comment at the top of each file states the
robot's g (:func:`gravity_note`): the thesis uses g = 10 m/s^2, not a simulator's usual 9.81.
"""

from __future__ import annotations

import math
import os
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import NamedTuple

from scara_control.model.params import JOINT_NAMES, Robot

__all__ = ["to_urdf", "to_mjcf", "gravity_note", "MJCF_INTEGRATORS", "THESIS_G", "URDF_EFFORT_LIMIT",
           "URDF_VELOCITY_LIMIT"]

MJCF_INTEGRATORS = ("Euler", "RK4", "implicit", "implicitfast", "discrete")
"""Values accepted for ``integrator`` by :func:`to_mjcf` (MuJoCo's ``<option integrator>``;
``"discrete"`` exists from MuJoCo 4.0 on)."""

URDF_EFFORT_LIMIT = 1e6
"""Placeholder URDF effort limit (N m, or N for ``d3``): large, so nothing is clipped."""

URDF_VELOCITY_LIMIT = 1e6
"""Placeholder URDF velocity limit (rad/s, or m/s for ``d3``): large, so nothing is clipped."""

# Visual sizes (m); they carry no mass and do not enter any computation.
_LINK_RADIUS = 0.03
_QUILL_RADIUS = 0.015
_TOOL_RADIUS = 0.025
_TOOL_HALF_LENGTH = 0.02


def _num(x: float) -> str:
    """A float in shortest round-trip form (``repr``), so parsers recover the exact float64."""
    return repr(float(x))


def _vec(*xs: float) -> str:
    return " ".join(_num(x) for x in xs)


def _check_robot(robot: object) -> Robot:
    if not isinstance(robot, Robot):
        raise ValueError(f"robot must be a scara_control.Robot, got {type(robot).__name__}")
    return robot


class _Link(NamedTuple):
    """One moving link and the joint that carries it (data shared by both exporters)."""

    name: str
    joint: str
    kind: str  # "revolute" or "prismatic"
    axis: tuple[float, float, float]
    origin: tuple[float, float, float]  # joint position in the parent link's frame
    mass: float
    com: tuple[float, float, float]  # centre of mass in the link's own frame
    inertia: float  # moment about the vertical axis through the centre of mass
    lower: float
    upper: float


def _links(robot: Robot) -> list[_Link]:
    z, down, o = (0.0, 0.0, 1.0), (0.0, 0.0, -1.0), (0.0, 0.0, 0.0)
    lo, hi = robot.q_min, robot.q_max
    q1, q2, d3, q4 = JOINT_NAMES
    return [
        _Link("link1", q1, "revolute", z, o, robot.m1, (robot.r1, 0.0, 0.0), robot.I1,
              lo[0], hi[0]),
        _Link("link2", q2, "revolute", z, (robot.a1, 0.0, 0.0), robot.m2, (robot.r2, 0.0, 0.0),
              robot.I2, lo[1], hi[1]),
        _Link("link3", d3, "prismatic", down, (robot.a2, 0.0, 0.0), robot.m3, o, robot.I3,
              lo[2], hi[2]),
        _Link("link4", q4, "revolute", z, o, robot.m4, o, robot.I4, lo[3], hi[3]),
    ]


THESIS_G = 10.0
"""The thesis's gravitational acceleration (Table 4.1), m/s^2: 10, not 9.81."""


def gravity_note(robot: Robot, fmt: str) -> str:
    """The comment at the top of an exported file: the robot's g, where the file carries it, and
    the thesis's g = 10 m/s^2 (a simulator's default 9.81 would not match its dynamics)."""
    where = ("URDF carries no gravity: set your simulator's gravity to match" if fmt == "URDF"
             else "<option gravity> below carries it")
    return (f" scara-control robot {robot.name!r}: its dynamics use g = {robot.g:g} m/s^2 along -z ({where}). "
            f"The thesis uses g = {THESIS_G:g} m/s^2, not 9.81. ")


def _serialise(root: ET.Element, note: str) -> str:
    ET.indent(root, space="  ")
    comment = ET.tostring(ET.Comment(note), encoding="unicode")
    return '<?xml version="1.0"?>\n' + comment + "\n" + ET.tostring(root, encoding="unicode") + "\n"


def _write(text: str, path: str | os.PathLike[str] | None, what: str) -> None:
    if path is None:
        return
    if not isinstance(path, str | os.PathLike):
        raise ValueError(f"path must be a file path (str or os.PathLike) or None, got {path!r}")
    p = Path(path)
    if str(path) == "" or p.is_dir():
        raise ValueError(f"path for the {what} file must name a file, got {str(path)!r}")
    try:
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(text, encoding="utf-8")
    except OSError as exc:
        raise OSError(
            f"cannot write the {what} file to {str(p)!r}: {exc.strerror or exc}"
        ) from exc


# ---------------------------------------------------------------------------------------- URDF
def to_urdf(robot: Robot, path: str | os.PathLike[str] | None = None) -> str:
    """URDF description of ``robot`` (see the module docstring for the conventions).

    Parameters
    ----------
    robot : Robot
    path : str or os.PathLike, optional
        If given, the text is also written there (parent directories are created).

    Returns
    -------
    str
        The URDF XML text.

    Raises
    ------
    ValueError
        If ``robot`` is not a :class:`Robot` or ``path`` is not a usable file name.
    OSError
        If the file cannot be written (the message names the path).
    """
    robot = _check_robot(robot)
    root = ET.Element("robot", name=robot.name)
    base = ET.SubElement(root, "link", name="base_link")
    _urdf_visual(base, "cylinder", radius=0.08, length=0.05, xyz=(0.0, 0.0, -0.025))
    parent = "base_link"
    for L in _links(robot):
        joint = ET.SubElement(root, "joint", name=L.joint, type=L.kind)
        ET.SubElement(joint, "parent", link=parent)
        ET.SubElement(joint, "child", link=L.name)
        ET.SubElement(joint, "origin", xyz=_vec(*L.origin), rpy="0 0 0")
        ET.SubElement(joint, "axis", xyz=_vec(*L.axis))
        ET.SubElement(
            joint, "limit",
            lower=_num(L.lower), upper=_num(L.upper),
            effort=_num(URDF_EFFORT_LIMIT), velocity=_num(URDF_VELOCITY_LIMIT),
        )
        link = ET.SubElement(root, "link", name=L.name)
        inertial = ET.SubElement(link, "inertial")
        ET.SubElement(inertial, "origin", xyz=_vec(*L.com), rpy="0 0 0")
        ET.SubElement(inertial, "mass", value=_num(L.mass))
        inertia = _num(L.inertia)
        ET.SubElement(
            inertial, "inertia", ixx=inertia, ixy="0", ixz="0", iyy=inertia, iyz="0", izz=inertia
        )
        if L.name == "link1":
            _urdf_link_visual(link, robot.a1)
        elif L.name == "link2":
            _urdf_link_visual(link, robot.a2)
        elif L.name == "link3":
            # Quill shaft above the tool point; it slides down with d3.
            length = robot.q_max[2] - robot.q_min[2] + 0.1
            _urdf_visual(link, "cylinder", radius=_QUILL_RADIUS, length=length,
                         xyz=(0.0, 0.0, length / 2.0))
        else:
            _urdf_visual(link, "cylinder", radius=_TOOL_RADIUS, length=2 * _TOOL_HALF_LENGTH,
                         xyz=(0.0, 0.0, 0.0))
        parent = L.name
    tool_joint = ET.SubElement(root, "joint", name="tool_joint", type="fixed")
    ET.SubElement(tool_joint, "parent", link="link4")
    ET.SubElement(tool_joint, "child", link="tool")
    ET.SubElement(tool_joint, "origin", xyz="0 0 0", rpy="0 0 0")
    ET.SubElement(root, "link", name="tool")
    text = _serialise(root, gravity_note(robot, "URDF"))
    _write(text, path, "URDF")
    return text


def _urdf_visual(link: ET.Element, shape: str, *, xyz: tuple[float, float, float],
                 rpy: tuple[float, float, float] = (0.0, 0.0, 0.0), **size: float) -> None:
    visual = ET.SubElement(link, "visual")
    ET.SubElement(visual, "origin", xyz=_vec(*xyz), rpy=_vec(*rpy))
    geometry = ET.SubElement(visual, "geometry")
    ET.SubElement(geometry, shape, {k: _num(v) for k, v in size.items()})


def _urdf_link_visual(link: ET.Element, length: float) -> None:
    # URDF cylinders lie along their local z: pitch by +pi/2 to lay them along the link's x.
    _urdf_visual(link, "cylinder", radius=_LINK_RADIUS, length=length,
                 xyz=(length / 2.0, 0.0, 0.0), rpy=(0.0, math.pi / 2.0, 0.0))


# ---------------------------------------------------------------------------------------- MJCF
def to_mjcf(
    robot: Robot,
    path: str | os.PathLike[str] | None = None,
    *,
    timestep: float = 1e-4,
    integrator: str = "RK4",
) -> str:
    """MJCF (MuJoCo) description of ``robot`` (see the module docstring for the conventions).

    Parameters
    ----------
    robot : Robot
    path : str or os.PathLike, optional
        If given, the text is also written there (parent directories are created).
    timestep : float
        Simulation time step in s, ``> 0`` and finite.
    integrator : {"Euler", "RK4", "implicit", "implicitfast", "discrete"}
        MuJoCo integrator (``"discrete"`` needs MuJoCo >= 4.0).

    Returns
    -------
    str
        The MJCF XML text. Actuator ``i`` (named after joint ``i``) applies ``ctrl[i]`` as the
        generalised force of joint ``i``.

    Raises
    ------
    ValueError
        On a non-positive or non-finite ``timestep``, an unknown ``integrator``, a ``robot`` that
        is not a :class:`Robot`, or a ``path`` that is not a usable file name.
    OSError
        If the file cannot be written (the message names the path).
    """
    robot = _check_robot(robot)
    try:
        dt = float(timestep)
    except (TypeError, ValueError):
        raise ValueError(f"timestep must be a real number in s, got {timestep!r}") from None
    if not math.isfinite(dt) or dt <= 0.0:
        raise ValueError(f"timestep must be positive and finite (s), got {timestep!r}")
    if not isinstance(integrator, str) or integrator not in MJCF_INTEGRATORS:
        raise ValueError(
            f"integrator must be one of {', '.join(MJCF_INTEGRATORS)}, got {integrator!r}"
        )

    root = ET.Element("mujoco", model=robot.name)
    ET.SubElement(root, "compiler", angle="radian", inertiafromgeom="false", autolimits="false")
    option = ET.SubElement(
        root, "option", timestep=_num(dt), integrator=integrator, gravity=_vec(0.0, 0.0, -robot.g)
    )
    ET.SubElement(option, "flag", contact="disable")
    default = ET.SubElement(root, "default")
    ET.SubElement(
        default, "joint", limited="false", damping="0", armature="0", frictionloss="0",
        stiffness="0",
    )
    ET.SubElement(default, "geom", mass="0", contype="0", conaffinity="0", group="1",
                  rgba="0.6 0.6 0.7 1")
    ET.SubElement(default, "motor", gear="1", ctrllimited="false", forcelimited="false")

    world = ET.SubElement(root, "worldbody")
    ET.SubElement(world, "geom", name="base", type="cylinder", size=_vec(0.08, 0.025),
                  pos=_vec(0.0, 0.0, -0.025), rgba="0.3 0.3 0.3 1")
    parent = world
    for L in _links(robot):
        body = ET.SubElement(parent, "body", name=L.name, pos=_vec(*L.origin))
        ET.SubElement(body, "inertial", pos=_vec(*L.com), mass=_num(L.mass),
                      diaginertia=_vec(L.inertia, L.inertia, L.inertia))
        jtype = "hinge" if L.kind == "revolute" else "slide"
        ET.SubElement(body, "joint", name=L.joint, type=jtype, pos="0 0 0",
                      axis=_vec(*L.axis), range=_vec(L.lower, L.upper))
        if L.name == "link1":
            ET.SubElement(body, "geom", name="link1", type="capsule", size=_num(_LINK_RADIUS),
                          fromto=_vec(0.0, 0.0, 0.0, robot.a1, 0.0, 0.0))
        elif L.name == "link2":
            ET.SubElement(body, "geom", name="link2", type="capsule", size=_num(_LINK_RADIUS),
                          fromto=_vec(0.0, 0.0, 0.0, robot.a2, 0.0, 0.0))
        elif L.name == "link3":
            length = robot.q_max[2] - robot.q_min[2] + 0.1
            ET.SubElement(body, "geom", name="quill", type="cylinder",
                          size=_vec(_QUILL_RADIUS, length / 2.0), pos=_vec(0.0, 0.0, length / 2.0))
        else:
            ET.SubElement(body, "geom", name="tool", type="cylinder",
                          size=_vec(_TOOL_RADIUS, _TOOL_HALF_LENGTH), rgba="0.8 0.3 0.2 1")
            ET.SubElement(body, "site", name="tool", pos="0 0 0", size=_num(0.01))
        parent = body

    actuator = ET.SubElement(root, "actuator")
    for jn in JOINT_NAMES:
        ET.SubElement(actuator, "motor", name=jn, joint=jn)
    text = _serialise(root, gravity_note(robot, "MJCF"))
    _write(text, path, "MJCF")
    return text
