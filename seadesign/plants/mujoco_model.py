"""The MuJoCo model of an SEA arm (``mujoco.MjSpec``), built from the same robot description as
the CasADi plant, ``ArmParameters``, in MuJoCo's idioms; ``seadesign.plants.mujoco_plant``
runs it.

* **links**, either of two forms:

  - ``robot.links`` (``_planar_chain``): a chain of bodies in the x-y plane, each with a hinge
    about z (the relative link angle qm), its mass at ``com`` along the body's x axis and its
    inertia about z; gravity along -y.
  - ``robot.urdf`` (``_urdf_chain``): the URDF with its scaled masses and inertias
    (``UrdfRobot.scaled_text``: joints off the chain fixed at their locked positions, as
    adam-robotics sees them; meshes kept only where they resolve, never colliding) loaded by
    ``MjSpec.from_string``, ``fusestatic`` off so that every link stays a body (the tip link
    included); gravity along -z. The spec's joints are MuJoCo's joints of the same names; joint
    limits dropped (the CasADi plant has none).

* **each SEA** (``add_sea``, the same for both forms): a rotor body on the link hinge's parent
  body, in the hinge's frame, with its own hinge (qJ, same axis) whose ``armature`` is the
  motor inertia J and whose ``damping`` is bJ; a fixed tendon ``qJ - qm`` with the spring's
  ``stiffness`` k (rest length 0); a ``motor`` actuator on the rotor hinge (ctrl = u, N m,
  unlimited: the controller saturates). The link hinge carries the link damping bm; both
  hinges' ``frictionloss`` is their side's Coulomb level.
* **payloads**: one massless body per slot, fixed to its link at the slot's point (``distance``
  along the link; for a URDF, ``urdf_dynamics.slot_point``), no joint; the plant sets its mass
  at run time.
* **ball**: a sphere geom of ``tip_radius`` at the tip and one on the world for the ball (a
  URDF arm's plane of contact is x-z and its ball a cylinder along y, ``seadesign.spec.urdf``:
  a long capsule there; only an arm moving in that plane may have one), one explicit contact
  ``pair`` (condim 3, elliptic cone, friction coefficient mu) whose ``solref`` the plant
  calibrates.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from seadesign.plants.parameters import Actuator, ArmParameters

Array = NDArray[np.float64]

#: Integrators by name; ``rk4`` (default) matches the CasADi plant's integrator, so that a
#: comparison sees the engines' models (contact, friction) and not their integration error.
INTEGRATORS = ("rk4", "implicitfast", "euler")
DEFAULT_INTEGRATOR = "rk4"

#: Contact impedance d (solimp dmin = dmax): the share of the reference acceleration the soft
#: contact imposes. Small: the force is the spring-damper law of ``a_ref`` (through ``R``)
#: and only ~d of the arm's applied force enters it directly (see the module docstring).
CONTACT_IMPEDANCE = 0.01

#: A body with a hinge needs positive mass and inertia in MuJoCo: these stand in for zero (the
#: rotor bodies, whose inertia is the hinge's armature, and massless bench links).
TINY_MASS = 1e-9
TINY_INERTIA = 1e-12

#: The tip's sphere when the spec's tip has no radius (the ball's radius shrinks by as much).
TINY_RADIUS = 1e-6

#: A URDF arm's ball is a cylinder along y (``seadesign.spec.urdf``): a capsule this long on
#: each side of the plane of contact (m).
URDF_BALL_HALF_LENGTH = 100.0


@dataclass(frozen=True)
class Layout:
    """Names in the MuJoCo model of one SEA arm, base to tip."""

    links: tuple[str, ...]  # link hinges (qm)
    rotors: tuple[str, ...]  # rotor hinges (qJ)
    payloads: tuple[str, ...]  # payload bodies, in slot order
    tip: str  # tip body
    contact: str | None  # the ball/tip pair


@dataclass(frozen=True)
class _Joint:
    """Where one SEA joint sits in the model: its link hinge, the body the hinge's body hangs
    on, and the hinge's frame in that parent (position, orientation; axis in that frame)."""

    name: str
    parent: Any
    pos: tuple[float, ...]
    quat: tuple[float, ...]
    axis: tuple[float, ...]


def add_sea(spec: Any, joint: _Joint, a: Actuator, i: int) -> str:
    """Add the SEA of one joint to ``spec``: a rotor body on the joint's parent body, in the
    joint's frame, with a hinge about the joint's axis of armature J and damping bJ, a fixed
    tendon ``rotor - link`` of stiffness k, and a motor on the rotor. Returns the rotor hinge's
    name. (The same for a planar chain and a URDF's joints.)"""
    import mujoco

    rotor = joint.parent.add_body(name=f"rotor{i}", pos=list(joint.pos), quat=list(joint.quat))
    rotor.mass = TINY_MASS
    rotor.inertia = [TINY_INERTIA] * 3
    rotor.explicitinertial = True
    # A tiny non-colliding geom keeps the explicit inertial if the model is written as XML.
    rotor.add_geom(
        type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[1e-3, 0, 0], contype=0, conaffinity=0, mass=0
    )
    name = f"motor{i}"
    j = rotor.add_joint(name=name, type=mujoco.mjtJoint.mjJNT_HINGE, axis=list(joint.axis))
    j.armature = a.motor_inertia
    j.damping = [a.motor_damping, 0, 0]
    t = spec.add_tendon(name=f"spring{i}")
    t.stiffness = [a.stiffness, 0, 0]
    t.springlength = [0.0, 0.0]
    t.wrap_joint(name, 1.0)
    t.wrap_joint(joint.name, -1.0)
    act = spec.add_actuator(name=f"u{i}", target=name, trntype=mujoco.mjtTrn.mjTRN_JOINT)
    act.set_to_motor()
    return name


_IDENTITY_QUAT = (1.0, 0.0, 0.0, 0.0)


def _planar_chain(p: ArmParameters) -> tuple[Any, list[_Joint], list[Any], list[Array], Array]:
    """The planar chain of ``p.links``: bodies in the x-y plane, hinges about z, gravity -y.
    Returns ``(spec, joints, link bodies, slot points, tip point)`` (points in the bodies'
    frames; the tip's in the last link's)."""
    import mujoco

    spec = mujoco.MjSpec()
    spec.modelname = "sea_arm"
    spec.option.gravity = [0.0, -p.gravity, 0.0]
    joints, bodies = [], []
    parent, at = spec.worldbody, (0.0, 0.0, 0.0)
    for i, lk in enumerate(p.links):
        body = parent.add_body(name=f"link{i}", pos=list(at))
        body.mass = max(lk.mass, TINY_MASS)
        izz = max(lk.inertia, TINY_INERTIA)
        body.inertia = [izz, izz, izz]
        body.ipos = [lk.com, 0.0, 0.0]
        body.explicitinertial = True
        name = f"joint{i}"
        body.add_joint(name=name, type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0, 0, 1])
        joints.append(_Joint(name, parent, at, _IDENTITY_QUAT, (0.0, 0.0, 1.0)))
        bodies.append(body)
        parent, at = body, (lk.length, 0.0, 0.0)
    slots = [np.array([s.distance, 0.0, 0.0]) for s in p.payload_slots]
    return spec, joints, bodies, slots, np.array([p.links[-1].length, 0.0, 0.0])


#: MuJoCo's options for a URDF: keep every link as a body (the tip link is often a massless
#: fixed child, which ``fusestatic`` would merge away), masses and inertias from the
#: ``<inertial>`` elements only (as adam-robotics: geometry never adds mass), and no visual
#: geoms unless the spec asks for its meshes (``robot.package_dirs``: kept for viewing).
_URDF_COMPILER = (
    '<mujoco><compiler fusestatic="false" discardvisual="{discard}" inertiafromgeom="false"/>'
    "</mujoco>"
)


def _urdf_chain(p: ArmParameters) -> tuple[Any, list[_Joint], list[Any], list[Array], Array]:
    """The URDF's chain (its scaled masses and inertias), gravity -z, as ``_planar_chain``.
    Joints off the chain come fixed at their locked positions (``UrdfRobot.scaled_text``, as
    adam-robotics sees them); the chain's joint limits are left out (the CasADi plant has none);
    a massless chain body (a frame link moved by a joint, its mass beyond it) gets
    ``TINY_MASS``/``TINY_INERTIA``, which MuJoCo needs of a body with a joint."""
    import xml.etree.ElementTree as ET

    import mujoco

    from seadesign.plants.urdf_dynamics import slot_point

    robot = p.urdf
    assert robot is not None
    # The engines' text (``UrdfRobot.scaled_text``): joints outside the chain already fixed,
    # geometry kept (given robot.package_dirs) only where its meshes resolve.
    root = ET.fromstring(robot.scaled_text(geometry=True))
    discard = "false" if robot.package_roots else "true"
    root.insert(0, ET.fromstring(_URDF_COMPILER.format(discard=discard)))
    spec = mujoco.MjSpec.from_string(ET.tostring(root, encoding="unicode"))
    spec.modelname = "sea_arm"
    spec.option.gravity = [0.0, 0.0, -p.gravity]
    for g in spec.geoms:  # the URDF's own geometry is for viewing: it never collides
        g.contype, g.conaffinity = 0, 0
    for j in list(spec.joints):
        if j.name not in robot.joints:
            spec.delete(j)
    joints, bodies = [], []
    for name, child in zip(robot.joints, robot.child_links, strict=True):
        hinge, body = spec.joint(name), spec.body(child)
        if body.mass < TINY_MASS:
            body.mass = TINY_MASS
            body.inertia = [max(float(c), TINY_INERTIA) for c in body.inertia]
            body.explicitinertial = True
        hinge.limited = mujoco.mjtLimited.mjLIMITED_FALSE
        hinge.actfrclimited = mujoco.mjtLimited.mjLIMITED_FALSE
        pos = np.asarray(body.pos) + _rotate(np.asarray(body.quat), np.asarray(hinge.pos))
        joints.append(
            _Joint(name, body.parent, _floats(pos), _floats(body.quat), _floats(hinge.axis))
        )
        bodies.append(body)
    slots = [np.array(slot_point(p, s.link, s.distance, s.offset)) for s in p.payload_slots]
    tip = spec.body(robot.tip_link)
    # The tip as a point of the last chain body (the tip link may be its fixed child).
    return spec, joints, bodies, slots, _in_body(tip, bodies[-1])


def _floats(v: ArrayLike) -> tuple[float, ...]:
    return tuple(float(c) for c in np.asarray(v, dtype=float))


def _rotate(quat: Array, v: Array) -> Array:
    import mujoco

    out = np.zeros(3)
    mujoco.mju_rotVecQuat(out, np.asarray(v, dtype=float), np.asarray(quat, dtype=float))
    return out


def _in_body(body: Any, ancestor: Any) -> Array:
    """The origin of ``body`` in the frame of its ``ancestor`` (through the bodies' poses)."""
    point = np.zeros(3)
    while body.name != ancestor.name:
        point = np.asarray(body.pos, dtype=float) + _rotate(np.asarray(body.quat), point)
        body = body.parent
        if body is None:
            raise ValueError(f"tip link is not below the chain's last link {ancestor.name!r}")
    return point


def build_spec(p: ArmParameters, integrator: str = DEFAULT_INTEGRATOR) -> tuple[Any, Layout]:
    """The MjSpec of the SEA arm ``p`` (its planar ``links`` or its ``urdf``) and the names of
    its parts."""
    import mujoco

    if integrator not in INTEGRATORS:
        raise ValueError(f"integrator must be one of {', '.join(INTEGRATORS)}, got {integrator!r}")
    spec, joints, bodies, slots, tip_at = _urdf_chain(p) if p.urdf is not None else _planar_chain(p)
    spec.option.integrator = {
        "rk4": mujoco.mjtIntegrator.mjINT_RK4,
        "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
        "euler": mujoco.mjtIntegrator.mjINT_EULER,
    }[integrator]
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    spec.option.tolerance = 1e-10
    links, rotors, payloads = [], [], []
    for i, (joint, a) in enumerate(zip(joints, p.actuators, strict=True)):
        hinge = spec.joint(joint.name)
        hinge.damping = [a.link_damping, 0, 0]
        hinge.frictionloss = p.link_friction[i].coulomb
        links.append(joint.name)
        rotors.append(add_sea(spec, joint, a, i))
        spec.joint(rotors[-1]).frictionloss = p.motor_friction[i].coulomb
    for s, (slot, at) in enumerate(zip(p.payload_slots, slots, strict=True)):
        b = bodies[slot.link].add_body(name=f"payload{s}", pos=[float(c) for c in at])
        b.mass = 0.0
        b.inertia = [0.0, 0.0, 0.0]
        b.ipos = [0.0, 0.0, 0.0]
        b.explicitinertial = True
        payloads.append(b.name)
    tip = bodies[-1]
    contact = None
    if p.ball is not None:
        ball = p.ball
        r = p.tip_radius if p.tip_radius > 0.0 else TINY_RADIUS
        R = ball.radius + p.tip_radius - r
        tip.add_geom(
            name="tip",
            type=mujoco.mjtGeom.mjGEOM_SPHERE,
            size=[r, 0, 0],
            pos=[float(c) for c in tip_at],
            contype=0,
            conaffinity=0,
            mass=0,
        )
        if p.urdf is None:
            # The disc of the x-y plane.
            shape = {"type": mujoco.mjtGeom.mjGEOM_SPHERE, "size": [R, 0, 0]}
            shape["pos"] = [ball.x, ball.y, 0.0]
        else:
            # Plane of contact x-z: a cylinder along y, as a long capsule; in the plane it is
            # the same disc (contact needs an arm whose joint axes are all along y, so the
            # tip's y never changes: seadesign.spec.urdf_checks refuses any other).
            L = URDF_BALL_HALF_LENGTH
            shape = {"type": mujoco.mjtGeom.mjGEOM_CAPSULE, "size": [R, 0, 0]}
            shape["fromto"] = [ball.x, -L, ball.y, ball.x, L, ball.y]
        spec.worldbody.add_geom(name="ball", contype=0, conaffinity=0, **shape)
        pair = spec.add_pair(name="contact", geomname1="ball", geomname2="tip")
        pair.condim = 3 if ball.has_friction else 1
        pair.friction = [ball.friction, ball.friction, 0.0, 0.0, 0.0]
        d = CONTACT_IMPEDANCE
        pair.solimp = [d, d, 0.001, 0.5, 2.0]
        # Placeholders: calibrated against the engine's regulariser on first contact.
        pair.solref = [-ball.stiffness, -ball.damping]
        contact = "contact"
    return spec, Layout(tuple(links), tuple(rotors), tuple(payloads), tip.name, contact)
