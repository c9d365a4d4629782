"""Writes a 7-DoF arm with KUKA LBR iiwa 14 kinematics, limits and primitive collisions."""

import numpy as np
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.tree import SpatialInertia

from drake_dex.modelgen.urdf import UrdfWriter, capsule_geometry, inertial_xml

# (joint origin xyz in the parent link, rpy, limit [rad], effort [Nm], child link mass [kg])
IIWA14_JOINTS = (
    ((0.0, 0.0, 0.1575), (0.0, 0.0, 0.0), 2.967, 320.0, 5.76),
    ((0.0, 0.0, 0.2025), (np.pi / 2, 0.0, np.pi), 2.094, 320.0, 6.35),
    ((0.0, 0.2045, 0.0), (np.pi / 2, 0.0, np.pi), 2.967, 176.0, 3.5),
    ((0.0, 0.0, 0.2155), (np.pi / 2, 0.0, 0.0), 2.094, 176.0, 3.5),
    ((0.0, 0.1845, 0.0), (-np.pi / 2, np.pi, 0.0), 2.967, 110.0, 3.5),
    ((0.0, 0.0, 0.2155), (np.pi / 2, 0.0, 0.0), 2.094, 40.0, 1.8),
    ((0.0, 0.081, 0.0), (-np.pi / 2, np.pi, 0.0), 3.054, 40.0, 1.2),
)
FLANGE_OFFSET = 0.045  # link 7 origin to the flange along its z axis [m]
LINK_RADIUS = (0.08, 0.07, 0.07, 0.065, 0.065, 0.06, 0.055)


def arm_joint_names() -> list[str]:
    return [f"iiwa_joint_{i + 1}" for i in range(7)]


def arm_urdf() -> str:
    """URDF text of the arm; its last frame `iiwa_flange` is where the hand mounts."""
    w = UrdfWriter("iiwa14")
    w.link(
        "iiwa_link_0",
        inertial_xml(
            SpatialInertia.SolidCylinderWithMass(5.0, 0.1, 0.15, [0, 0, 1]).Shift([0, 0, -0.075])
        ),
        capsules=[capsule_geometry(np.array([0, 0, 0.05]), np.array([0, 0, 0.1]), 0.1)],
        color=(0.3, 0.3, 0.3, 1.0),
    )
    for i, (xyz, rpy, limit, effort, mass) in enumerate(IIWA14_JOINTS):
        # The link spans from its joint origin to the next joint origin (or the flange).
        end = np.array(IIWA14_JOINTS[i + 1][0]) if i + 1 < 7 else np.array([0, 0, FLANGE_OFFSET])
        start = np.zeros(3)
        length = max(float(np.linalg.norm(end)), 1e-3)
        radius = LINK_RADIUS[i]
        M = SpatialInertia.SolidCapsuleWithMass(mass, radius, length, (end - start) / length)
        w.link(
            f"iiwa_link_{i + 1}",
            inertial_xml(M.Shift(-(start + end) / 2)),
            capsules=[
                capsule_geometry(start + 0.25 * (end - start), end - 0.1 * (end - start), radius)
            ]
            if i + 1 < 7
            else [],
            color=(0.95, 0.5, 0.1, 1.0) if i % 2 == 0 else (0.9, 0.9, 0.9, 1.0),
        )
        w.revolute(
            f"iiwa_joint_{i + 1}",
            f"iiwa_link_{i}",
            f"iiwa_link_{i + 1}",
            RigidTransform(RollPitchYaw(rpy), xyz),
            (-limit, limit),
            effort,
            velocity=1.5,
            damping=0.5,
        )
    w.link(
        "iiwa_flange", inertial_xml(SpatialInertia.SolidSphereWithMass(0.01, 0.01)), collision=False
    )
    w.fixed(
        "iiwa_flange_joint", "iiwa_link_7", "iiwa_flange", RigidTransform([0, 0, FLANGE_OFFSET])
    )
    # Neighbouring capsules overlap at the joints by construction.
    w.collision_filter_group("arm_links", [f"iiwa_link_{i}" for i in range(8)])
    return w.text()
