"""Writes the DLR Hand II model (URDF) from the kinematic data of REFERENCE section 2.

The public DLR URDF has all-zero inertias; here every link's inertia is computed from its
primitive collision geometry and the listed mass (Drake's SpatialInertia factories), so
the file is physically meaningful. Collision geometry is primitives only (capsules, box,
spheres: rounded fingertips) so point contact stays fast.

Regenerate with `drake-dex models generate`; a test checks the shipped file is current.
"""

from dataclasses import dataclass

import numpy as np
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from pydrake.multibody.tree import SpatialInertia

from drake_dex.modelgen.urdf import (
    UrdfWriter,
    capsule_geometry,
    inertial_xml,
)

FINGER_NAMES = ("f1", "f2", "f3", "f4")  # f4 is the thumb.
# Finger base transforms X_HFb (xyz [m], rpy [rad]) from the authors' public URDF.
FINGER_BASES: dict[str, tuple[tuple[float, float, float], tuple[float, float, float]]] = {
    "f1": ((-0.005785, -0.061149, 0.132621), (0.144645, -1.485459, -2.446542)),
    "f2": ((-0.048151, -0.012102, 0.133300), (-0.384641, -1.337290, -2.708520)),
    "f3": ((-0.045982, 0.027692, 0.138844), (-0.384641, -1.337290, -2.708520)),
    "f4": ((0.052264, 0.026986, 0.102620), (0.547040, -0.982373, -0.578402)),
}
ACTUATED_JOINT_SUFFIXES = ("proximal", "knuckle", "middle")
JOINT_LIMITS = {
    "proximal": (-0.5, 0.5),
    "knuckle": (-0.34, 1.5),
    "middle": (-0.13, 1.7),
    "distal": (-0.13, 1.7),
}


@dataclass(frozen=True)
class HandGeometry:
    """Link masses [kg] and primitive dimensions [m] of one DLR Hand II finger and palm."""

    palm_mass: float = 1.0
    base_mass: float = 0.1
    knuckle_mass: float = 0.1
    middle_mass: float = 0.075
    distal_mass: float = 0.025
    knuckle_length: float = 0.075
    middle_length: float = 0.040
    distal_length: float = 0.030  # joint to fingertip sphere centre.
    knuckle_radius: float = 0.011
    middle_radius: float = 0.010
    distal_radius: float = 0.0095
    base_radius: float = 0.012
    # Palm box in H; its top face (z = 0.10) lies just below the finger bases.
    palm_center: tuple[float, float, float] = (0.0, -0.012, 0.05)
    palm_size: tuple[float, float, float] = (0.11, 0.13, 0.10)
    effort_limit: float = 1.0  # [Nm], REFERENCE section 3 (ICRA23).


def _capsule_link_inertia(mass: float, radius: float, start: np.ndarray, end: np.ndarray):
    """SpatialInertia about the link origin of a solid capsule between two points."""
    axis = end - start
    length = float(np.linalg.norm(axis))
    M_Bcm = SpatialInertia.SolidCapsuleWithMass(mass, radius, length, axis / length)
    return M_Bcm.Shift(-(start + end) / 2.0)


def hand_urdf(geometry: HandGeometry = HandGeometry()) -> str:
    """Returns the DLR Hand II URDF text (12 actuated joints, 4 coupled distal joints)."""
    g = geometry
    w = UrdfWriter("dlr_hand_ii")
    M_palm = SpatialInertia.SolidBoxWithMass(g.palm_mass, *g.palm_size).Shift(
        -np.array(g.palm_center)
    )
    w.link(
        "hand_base",
        inertial_xml(M_palm),
        box=(RigidTransform(np.array(g.palm_center)), g.palm_size),
        color=(0.25, 0.25, 0.28, 1.0),
    )
    for f in FINGER_NAMES:
        xyz, rpy = FINGER_BASES[f]
        X_HFb = RigidTransform(RollPitchYaw(rpy), xyz)
        # Finger base: a short capsule around the two intersecting joint axes.
        w.link(
            f"{f}_base",
            inertial_xml(SpatialInertia.SolidSphereWithMass(g.base_mass, g.base_radius)),
            sphere=(RigidTransform(), g.base_radius),
            color=(0.5, 0.5, 0.55, 1.0),
        )
        w.revolute(
            f"{f}_proximal",
            "hand_base",
            f"{f}_base",
            X_HFb,
            JOINT_LIMITS["proximal"],
            g.effort_limit,
        )
        # Knuckle link: along its x axis; the flexion axis is z of a frame rolled by pi/2.
        start, end = np.array([0.008, 0, 0]), np.array([g.knuckle_length - 0.008, 0, 0])
        w.link(
            f"{f}_knuckle",
            inertial_xml(_capsule_link_inertia(g.knuckle_mass, g.knuckle_radius, start, end)),
            capsule=capsule_geometry(start, end, g.knuckle_radius),
            color=(0.75, 0.75, 0.78, 1.0),
        )
        X_FbK = RigidTransform(RollPitchYaw(np.pi / 2, 0, 0), [0, 0, 0])
        w.revolute(
            f"{f}_knuckle",
            f"{f}_base",
            f"{f}_knuckle",
            X_FbK,
            JOINT_LIMITS["knuckle"],
            g.effort_limit,
        )
        start, end = np.array([0.006, 0, 0]), np.array([g.middle_length - 0.006, 0, 0])
        w.link(
            f"{f}_middle",
            inertial_xml(_capsule_link_inertia(g.middle_mass, g.middle_radius, start, end)),
            capsule=capsule_geometry(start, end, g.middle_radius),
            color=(0.75, 0.75, 0.78, 1.0),
        )
        X_KM = RigidTransform([g.knuckle_length, 0, 0])
        w.revolute(
            f"{f}_middle",
            f"{f}_knuckle",
            f"{f}_middle",
            X_KM,
            JOINT_LIMITS["middle"],
            g.effort_limit,
        )
        # Distal link: its frame is yawed by -pi/2, so the finger continues along its +y.
        start, end = np.array([0, 0.005, 0]), np.array([0, g.distal_length, 0])
        w.link(
            f"{f}_distal",
            inertial_xml(_capsule_link_inertia(g.distal_mass, g.distal_radius, start, end)),
            capsule=capsule_geometry(start, end, g.distal_radius),
            color=(0.85, 0.55, 0.2, 1.0),
        )
        X_MD = RigidTransform(
            RotationMatrix(RollPitchYaw(0, 0, -np.pi / 2)), [g.middle_length, 0, 0]
        )
        w.revolute(
            f"{f}_distal",
            f"{f}_middle",
            f"{f}_distal",
            X_MD,
            JOINT_LIMITS["distal"],
            effort=None,
            mimic=f"{f}_middle",
        )
    # Links inside the hand never collide with each other: palm against finger bases and
    # knuckles would otherwise be in permanent contact, and the fingers are kept apart by
    # their abduction limits.
    w.collision_filter_group(
        "hand_internal",
        ["hand_base"]
        + [f"{f}_{link}" for f in FINGER_NAMES for link in ("base", "knuckle", "middle", "distal")],
    )
    return w.text()


def actuated_joint_names() -> list[str]:
    """The 12 actuated joint names in the hand's canonical order (finger-major)."""
    return [f"{f}_{j}" for f in FINGER_NAMES for j in ACTUATED_JOINT_SUFFIXES]


def fingertip_body_names() -> list[str]:
    return [f"{f}_distal" for f in FINGER_NAMES]
