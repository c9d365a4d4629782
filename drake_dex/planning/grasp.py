"""The `Grasp` record passed between stages, and its .npz storage."""

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from pydrake.common.yaml import yaml_dump_typed, yaml_load_typed
from pydrake.math import RigidTransform

from drake_dex.io import atomic_write
from drake_dex.objects import ObjectSpec


@dataclass
class Grasp:
    """A candidate grasp: hand pose in the object frame and the 12 joint angles.

    `q` are the joint angles at first contact; the executed targets squeeze beyond them by
    the planner's `squeeze` (stored as `q_desired`).
    """

    object_name: str
    X_OH: RigidTransform  # hand base pose in the object frame
    q: np.ndarray  # (12,) joint angles at contact [rad]
    q_desired: np.ndarray  # (12,) impedance targets that hold the grasp [rad]
    quality: float  # torque-budget epsilon quality [N]
    robust_quality: float = 0.0  # the quality's low quantile under pose noise [N]
    stable: bool | None = None  # None until tested in simulation
    fingers_in_contact: int = 0
    extras: dict = field(default_factory=dict)

    @property
    def X_HO(self) -> RigidTransform:
        return self.X_OH.inverse()


def save_grasps(path: Path | str, grasps: list[Grasp], metadata: dict | None = None) -> Path:
    """Writes grasps to a compressed .npz atomically (one array per field)."""
    if not grasps:
        raise ValueError(f"no grasps to save to {path}")
    names = {g.object_name for g in grasps}
    if len(names) != 1:
        raise ValueError(f"grasps of several objects {sorted(names)} cannot share one file")
    arrays = {
        "object_name": np.array(grasps[0].object_name),
        "X_OH": np.stack([g.X_OH.GetAsMatrix4() for g in grasps]),
        "q": np.stack([g.q for g in grasps]),
        "q_desired": np.stack([g.q_desired for g in grasps]),
        "quality": np.array([g.quality for g in grasps]),
        "robust_quality": np.array([g.robust_quality for g in grasps]),
        "stable": np.array([-1 if g.stable is None else int(g.stable) for g in grasps]),
        "fingers_in_contact": np.array([g.fingers_in_contact for g in grasps]),
    }
    for key, value in (metadata or {}).items():
        arrays[f"meta_{key}"] = np.array(value)
    return atomic_write(path, lambda f: np.savez_compressed(f, **arrays), binary=True)


def load_grasps(path: Path | str, stable_only: bool = False) -> list[Grasp]:
    """Reads grasps written by `save_grasps`."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"grasp file {path} not found")
    data = np.load(path)
    name = str(data["object_name"])
    grasps = []
    for i in range(len(data["q"])):
        stable = int(data["stable"][i])
        grasp = Grasp(
            object_name=name,
            X_OH=RigidTransform(data["X_OH"][i]),
            q=data["q"][i].copy(),
            q_desired=data["q_desired"][i].copy(),
            quality=float(data["quality"][i]),
            robust_quality=float(data["robust_quality"][i]),
            stable=None if stable < 0 else bool(stable),
            fingers_in_contact=int(data["fingers_in_contact"][i]),
        )
        if not stable_only or grasp.stable:
            grasps.append(grasp)
    return grasps


def save_grasp_object(path: Path | str, grasps: list[Grasp], spec: ObjectSpec, **metadata) -> Path:
    """`save_grasps` that also stores the object itself (YAML), for objects not registered
    by name (the shape pool, meshes); `load_grasp_object` reads it back."""
    return save_grasps(path, grasps, metadata={**metadata, "object_spec": yaml_dump_typed(spec)})


def load_grasp_object(path: Path | str) -> ObjectSpec:
    """The object stored by `save_grasp_object` in a grasp file."""
    with np.load(Path(path)) as data:
        if "meta_object_spec" not in data:
            raise ValueError(
                f"grasp file {path} does not hold its object (write it with save_grasp_object)"
            )
        text = str(data["meta_object_spec"])
    return yaml_load_typed(schema=ObjectSpec, data=text, defaults=ObjectSpec())
