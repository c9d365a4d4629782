"""Object shapes: the paper's cuboid, the 13-object evaluation set and random primitives.

Every object is a compound of primitives (box, cylinder, capsule, sphere, ellipsoid) posed
in the object frame O. The same description gives the Drake model (SDF, primitive
collision geometry: point contact stays fast), the surface mesh (trimesh, for perception
and the shape encoding) and the inertia (from the mesh volume and the density).
"""

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import trimesh
from pydrake.math import RigidTransform, RollPitchYaw

WOOD_DENSITY = 500.0  # [kg/m^3]; the 4 x 8 x 20 cm cuboid then weighs 0.32 kg.
ANALYTIC_KINDS = ("box", "cylinder", "capsule", "sphere", "ellipsoid")
PRIMITIVE_KINDS = (*ANALYTIC_KINDS, "mesh")


@dataclass
class Primitive:
    """One primitive of an object, posed in the object frame.

    `size` by kind: box (x, y, z) edge lengths; cylinder and capsule (radius, length of
    the cylindrical part along local z); sphere (radius,); ellipsoid (a, b, c) semi-axes;
    mesh (scale,) of the watertight mesh in `file` (OBJ, STL, ...; metres after scaling).
    Drake's point contact uses a mesh's convex hull as its collision geometry.
    """

    kind: str = "box"
    size: list[float] = field(default_factory=lambda: [0.04, 0.08, 0.2])
    xyz: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])  # p_OP [m]
    rpy: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])  # R_OP [rad]
    file: str = ""  # mesh file (kind "mesh" only)

    def __post_init__(self) -> None:
        expected = {"box": 3, "cylinder": 2, "capsule": 2, "sphere": 1, "ellipsoid": 3, "mesh": 1}
        if self.kind not in expected:
            raise ValueError(
                f"primitive kind {self.kind!r} unknown; known kinds: {', '.join(PRIMITIVE_KINDS)}"
            )
        if len(self.size) != expected[self.kind]:
            raise ValueError(f"{self.kind} size {self.size} must have {expected[self.kind]} values")
        if not all(np.isfinite(s) and s > 0 for s in self.size):
            raise ValueError(f"{self.kind} size {self.size} must be positive and finite")
        if (self.kind == "mesh") != bool(self.file):
            raise ValueError(
                f"file {self.file!r} given for a {self.kind}: a file belongs to kind mesh only, "
                "and a mesh needs one"
            )
        if self.kind == "mesh":
            self._load_mesh()

    def _load_mesh(self) -> trimesh.Trimesh:
        """The scaled mesh in the primitive frame; ValueError naming the file if unusable."""
        path = Path(self.file)
        if not path.is_file():
            raise ValueError(f"mesh file {self.file!r} does not exist")
        try:
            mesh = trimesh.load(path, force="mesh")
        except Exception as error:
            raise ValueError(f"mesh file {self.file!r} could not be read: {error}") from error
        if not isinstance(mesh, trimesh.Trimesh) or mesh.is_empty or len(mesh.faces) == 0:
            raise ValueError(f"mesh file {self.file!r} holds an empty mesh")
        if not mesh.is_watertight:
            raise ValueError(
                f"mesh file {self.file!r} is not watertight (volume and inertia are undefined)"
            )
        mesh.apply_scale(self.size[0])
        return mesh

    @property
    def X_OP(self) -> RigidTransform:
        return RigidTransform(RollPitchYaw(self.rpy), self.xyz)

    def mesh(self) -> trimesh.Trimesh:
        """Surface mesh of this primitive in the object frame."""
        s = self.size
        if self.kind == "box":
            m = trimesh.creation.box(extents=s)
        elif self.kind == "cylinder":
            m = trimesh.creation.cylinder(radius=s[0], height=s[1], sections=48)
        elif self.kind == "capsule":
            m = trimesh.creation.capsule(radius=s[0], height=s[1], count=[24, 24])
        elif self.kind == "sphere":
            m = trimesh.creation.icosphere(subdivisions=3, radius=s[0])
        elif self.kind == "mesh":
            m = self._load_mesh()
        else:
            m = trimesh.creation.icosphere(subdivisions=3, radius=1.0)
            m.apply_scale(s)
        m.apply_transform(self.X_OP.GetAsMatrix4())
        return m

    def sdf_geometry(self) -> str:
        s = self.size
        if self.kind == "box":
            return f"<box><size>{s[0]:.6g} {s[1]:.6g} {s[2]:.6g}</size></box>"
        if self.kind == "cylinder":
            return f"<cylinder><radius>{s[0]:.6g}</radius><length>{s[1]:.6g}</length></cylinder>"
        if self.kind == "capsule":
            return f"<capsule><radius>{s[0]:.6g}</radius><length>{s[1]:.6g}</length></capsule>"
        if self.kind == "sphere":
            return f"<sphere><radius>{s[0]:.6g}</radius></sphere>"
        if self.kind == "mesh":
            uri = Path(self.file).resolve().as_uri()
            return f"<mesh><uri>{uri}</uri><scale>{s[0]:.6g} {s[0]:.6g} {s[0]:.6g}</scale></mesh>"
        return f"<ellipsoid><radii>{s[0]:.6g} {s[1]:.6g} {s[2]:.6g}</radii></ellipsoid>"


@dataclass
class ObjectSpec:
    """A rigid object: a compound of primitives with a uniform density."""

    name: str = "cuboid"
    primitives: list[Primitive] = field(default_factory=lambda: [Primitive()])
    density: float = WOOD_DENSITY  # [kg/m^3]
    mass: float | None = None  # [kg]; overrides the density when given.
    color: list[float] = field(default_factory=lambda: [0.8, 0.65, 0.4, 1.0])

    def __post_init__(self) -> None:
        if not self.primitives:
            raise ValueError(f"object {self.name!r} has no primitives")
        if not (np.isfinite(self.density) and self.density > 0):
            raise ValueError(f"object {self.name!r} density {self.density} must be positive")
        if self.mass is not None and not (np.isfinite(self.mass) and self.mass > 0):
            raise ValueError(f"object {self.name!r} mass {self.mass} must be positive")

    def mesh(self) -> trimesh.Trimesh:
        """Watertight surface mesh of the union of the primitives, in the object frame O."""
        meshes = [p.mesh() for p in self.primitives]
        if len(meshes) == 1:
            return meshes[0]
        return trimesh.boolean.union(meshes, engine="manifold")

    def mass_properties(self) -> tuple[float, np.ndarray, np.ndarray]:
        """(mass [kg], p_OScm [m], I_SScm_O [kg m^2]) from the mesh volume."""
        mesh = self.mesh()
        volume = float(mesh.volume)
        mass = self.mass if self.mass is not None else self.density * volume
        I_unit = np.asarray(mesh.moment_inertia) / volume  # per unit density -> per unit mass
        return mass, np.asarray(mesh.center_mass), I_unit * mass

    def sdf(self) -> str:
        """SDF text of a free body named `object` with primitive collision geometry."""
        mass, p_OScm, I = self.mass_properties()
        rgba = " ".join(f"{c:.3g}" for c in self.color)
        shapes = []
        for i, p in enumerate(self.primitives):
            pose = " ".join(f"{v:.6g}" for v in [*p.xyz, *p.rpy])
            shapes.append(
                f'<collision name="collision_{i}"><pose>{pose}</pose>'
                f"<geometry>{p.sdf_geometry()}</geometry></collision>"
                f'<visual name="visual_{i}"><pose>{pose}</pose>'
                f"<geometry>{p.sdf_geometry()}</geometry>"
                f"<material><diffuse>{rgba}</diffuse></material></visual>"
            )
        com = " ".join(f"{v:.6g}" for v in p_OScm)
        return (
            '<?xml version="1.0"?>\n<sdf version="1.9">\n'
            f'<model name="{self.name}">\n<link name="object">\n'
            f"<inertial><pose>{com} 0 0 0</pose><mass>{mass:.6g}</mass><inertia>"
            f"<ixx>{I[0, 0]:.6g}</ixx><ixy>{I[0, 1]:.6g}</ixy><ixz>{I[0, 2]:.6g}</ixz>"
            f"<iyy>{I[1, 1]:.6g}</iyy><iyz>{I[1, 2]:.6g}</iyz><izz>{I[2, 2]:.6g}</izz>"
            "</inertia></inertial>\n" + "\n".join(shapes) + "\n</link>\n</model>\n</sdf>\n"
        )

    def max_radius(self) -> float:
        """Largest distance from the object origin to its surface [m] (torque scaling)."""
        return float(np.max(np.linalg.norm(self.mesh().vertices, axis=1)))


def _p(kind: str, size: list[float], xyz=(0.0, 0.0, 0.0), rpy=(0.0, 0.0, 0.0)) -> Primitive:
    return Primitive(kind=kind, size=list(size), xyz=list(xyz), rpy=list(rpy))


def _evaluation_objects() -> dict[str, ObjectSpec]:
    """Objects 0-7: hand-scale primitives; 8-12: non-convex compounds (out of distribution)."""
    h = np.pi / 2
    specs = [
        ObjectSpec("cube", [_p("box", [0.06, 0.06, 0.06])]),
        ObjectSpec("box_flat", [_p("box", [0.04, 0.07, 0.11])]),
        ObjectSpec("cylinder_short", [_p("cylinder", [0.032, 0.06])]),
        ObjectSpec("cylinder_long", [_p("cylinder", [0.022, 0.13])]),
        ObjectSpec("capsule", [_p("capsule", [0.025, 0.08])]),
        ObjectSpec("ellipsoid", [_p("ellipsoid", [0.03, 0.04, 0.055])]),
        ObjectSpec("sphere", [_p("sphere", [0.037])]),
        ObjectSpec("ellipsoid_flat", [_p("ellipsoid", [0.022, 0.045, 0.06])]),
        ObjectSpec(
            "l_shape",
            [
                _p("box", [0.03, 0.03, 0.11], xyz=(0, 0, 0)),
                _p("box", [0.07, 0.03, 0.03], xyz=(0.05, 0, -0.04)),
            ],
        ),
        ObjectSpec(
            "t_shape",
            [
                _p("box", [0.03, 0.03, 0.09], xyz=(0, 0, -0.015)),
                _p("box", [0.11, 0.03, 0.03], xyz=(0, 0, 0.045)),
            ],
        ),
        ObjectSpec(
            "cross",
            [
                _p("box", [0.03, 0.03, 0.12]),
                _p("box", [0.12, 0.03, 0.03]),
                _p("box", [0.03, 0.10, 0.03]),
            ],
        ),
        ObjectSpec(
            "mug",
            [
                _p("cylinder", [0.035, 0.09]),
                _p("capsule", [0.008, 0.05], xyz=(0.05, 0, 0)),
                _p("capsule", [0.008, 0.02], xyz=(0.043, 0, 0.025), rpy=(0, h, 0)),
                _p("capsule", [0.008, 0.02], xyz=(0.043, 0, -0.025), rpy=(0, h, 0)),
            ],
        ),
        ObjectSpec(
            "bent_bar",
            [
                # Two 8 cm capsules meeting at (0, 0, -0.005), bent by 0.8 rad.
                _p("capsule", [0.015, 0.08], xyz=(0, 0, 0.035)),
                _p("capsule", [0.015, 0.08], xyz=(0.0287, 0, -0.0329), rpy=(0, -0.8, 0)),
            ],
        ),
    ]
    return {s.name: s for s in specs}


CUBOID = ObjectSpec("cuboid", [_p("box", [0.04, 0.08, 0.20])])
EVALUATION_OBJECTS: dict[str, ObjectSpec] = _evaluation_objects()
OBJECTS: dict[str, ObjectSpec] = {"cuboid": CUBOID, **EVALUATION_OBJECTS}


def get_object(name: str) -> ObjectSpec:
    """The registered object `name`; the error lists the known objects."""
    if name not in OBJECTS:
        raise ValueError(f"object {name!r} not found; known objects: {', '.join(OBJECTS)}")
    return OBJECTS[name]


def is_registered(spec: ObjectSpec) -> bool:
    """Whether `spec` is a registered object, unmodified (its shipped files then apply)."""
    return OBJECTS.get(spec.name) == spec


def evaluation_object_names() -> list[str]:
    """The 13 evaluation objects in the paper's order (0-7 in distribution, 8-12 out)."""
    return list(EVALUATION_OBJECTS)


def random_primitive_object(rng: np.random.Generator, name: str = "random") -> ObjectSpec:
    """A random single-primitive object of hand scale (the shape agent's training set)."""
    kind = ANALYTIC_KINDS[rng.integers(len(ANALYTIC_KINDS))]
    if kind == "box":
        size = rng.uniform([0.035, 0.035, 0.05], [0.07, 0.08, 0.14])
    elif kind in ("cylinder", "capsule"):
        size = rng.uniform([0.018, 0.03], [0.036, 0.11])
    elif kind == "sphere":
        size = rng.uniform([0.025], [0.04])
    else:
        size = rng.uniform([0.02, 0.03, 0.04], [0.035, 0.05, 0.065])
    return ObjectSpec(name, [Primitive(kind=kind, size=[float(s) for s in size])])
