"""A small URDF writer for primitive-geometry robots (links, revolute/fixed joints, filters)."""

from dataclasses import dataclass

import numpy as np
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from pydrake.multibody.tree import SpatialInertia


def _origin(X: RigidTransform) -> str:
    xyz = " ".join(f"{v:.6g}" for v in X.translation())
    rpy = " ".join(f"{v:.6g}" for v in RollPitchYaw(X.rotation()).vector())
    return f'<origin xyz="{xyz}" rpy="{rpy}"/>'


def inertial_xml(M_BBo_B: SpatialInertia) -> str:
    """URDF <inertial> block for a spatial inertia about the link origin."""
    mass = M_BBo_B.get_mass()
    p_BoBcm = M_BBo_B.get_com()
    M_Bcm = M_BBo_B.Shift(p_BoBcm)
    I = M_Bcm.CalcRotationalInertia().CopyToFullMatrix3()
    xyz = " ".join(f"{v:.6g}" for v in p_BoBcm)
    return (
        f'<inertial><origin xyz="{xyz}" rpy="0 0 0"/><mass value="{mass:.6g}"/>'
        f'<inertia ixx="{I[0, 0]:.6g}" ixy="{I[0, 1]:.6g}" ixz="{I[0, 2]:.6g}" '
        f'iyy="{I[1, 1]:.6g}" iyz="{I[1, 2]:.6g}" izz="{I[2, 2]:.6g}"/></inertial>'
    )


@dataclass(frozen=True)
class CapsuleGeometry:
    """A capsule between two points of a link frame."""

    X_LG: RigidTransform
    radius: float
    length: float


def capsule_geometry(start: np.ndarray, end: np.ndarray, radius: float) -> CapsuleGeometry:
    """Capsule whose axis (URDF: local z) runs from `start` to `end` in the link frame."""
    axis = np.asarray(end, float) - np.asarray(start, float)
    length = float(np.linalg.norm(axis))
    R = RotationMatrix.MakeFromOneVector(axis / length, 2)
    return CapsuleGeometry(
        RigidTransform(R, (np.asarray(start) + np.asarray(end)) / 2), radius, length
    )


class UrdfWriter:
    """Accumulates links and joints and returns the URDF text."""

    def __init__(self, robot_name: str):
        self._lines = [
            '<?xml version="1.0"?>',
            f'<robot name="{robot_name}" xmlns:drake="http://drake.mit.edu">',
        ]

    def link(
        self,
        name: str,
        inertial: str,
        *,
        box: tuple[RigidTransform, tuple[float, float, float]] | None = None,
        sphere: tuple[RigidTransform, float] | None = None,
        capsule: CapsuleGeometry | None = None,
        capsules: list[CapsuleGeometry] | None = None,
        color: tuple[float, float, float, float] = (0.7, 0.7, 0.7, 1.0),
        collision: bool = True,
    ) -> None:
        shapes = []
        if box is not None:
            X, size = box
            shapes.append((X, f'<box size="{size[0]:.6g} {size[1]:.6g} {size[2]:.6g}"/>'))
        if sphere is not None:
            X, r = sphere
            shapes.append((X, f'<sphere radius="{r:.6g}"/>'))
        for c in ([capsule] if capsule else []) + (capsules or []):
            shapes.append((c.X_LG, f'<capsule radius="{c.radius:.6g}" length="{c.length:.6g}"/>'))
        rgba = " ".join(f"{v:.3g}" for v in color)
        self._lines.append(f'  <link name="{name}">')
        self._lines.append(f"    {inertial}")
        for i, (X, geom) in enumerate(shapes):
            self._lines.append(
                f'    <visual name="{name}_visual_{i}">{_origin(X)}<geometry>{geom}</geometry>'
                f'<material><color rgba="{rgba}"/></material></visual>'
            )
            if collision:
                self._lines.append(
                    f'    <collision name="{name}_collision_{i}">{_origin(X)}'
                    f"<geometry>{geom}</geometry></collision>"
                )
        self._lines.append("  </link>")

    def revolute(
        self,
        name: str,
        parent: str,
        child: str,
        X_PJ: RigidTransform,
        limits: tuple[float, float],
        effort: float | None,
        *,
        axis: tuple[float, float, float] = (0, 0, 1),
        velocity: float = 10.0,
        mimic: str | None = None,
        damping: float = 0.0,
    ) -> None:
        """A revolute joint; actuated (with a transmission) when `effort` is given."""
        effort_attr = f' effort="{effort:.6g}"' if effort is not None else ""
        self._lines += [
            f'  <joint name="{name}" type="revolute">',
            f'    <parent link="{parent}"/><child link="{child}"/>{_origin(X_PJ)}',
            f'    <axis xyz="{axis[0]:g} {axis[1]:g} {axis[2]:g}"/>',
            f'    <limit lower="{limits[0]:.6g}" upper="{limits[1]:.6g}"'
            f'{effort_attr} velocity="{velocity:g}"/>',
            f'    <dynamics damping="{damping:g}"/>',
        ]
        if mimic is not None:
            self._lines.append(f'    <mimic joint="{mimic}" multiplier="1" offset="0"/>')
        self._lines.append("  </joint>")
        if effort is not None:
            self._lines += [
                f'  <transmission name="{name}_transmission">'
                "<type>transmission_interface/SimpleTransmission</type>",
                f'    <joint name="{name}">'
                "<hardwareInterface>EffortJointInterface</hardwareInterface></joint>",
                f'    <actuator name="{name}_actuator"/></transmission>',
            ]

    def fixed(self, name: str, parent: str, child: str, X_PC: RigidTransform) -> None:
        self._lines.append(
            f'  <joint name="{name}" type="fixed"><parent link="{parent}"/><child link="{child}"/>'
            f"{_origin(X_PC)}</joint>"
        )

    def collision_filter_group(self, name: str, members: list[str]) -> None:
        """Drake extension: no collisions among `members`."""
        self._lines.append(f'  <drake:collision_filter_group name="{name}">')
        self._lines += [f'    <drake:member link="{m}"/>' for m in members]
        self._lines.append(f'    <drake:ignored_collision_filter_group name="{name}"/>')
        self._lines.append("  </drake:collision_filter_group>")

    def text(self) -> str:
        return "\n".join(self._lines + ["</robot>", ""])
