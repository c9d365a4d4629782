"""Regenerates every file under `models/` that is derived from code (hand, arm, objects)."""

from pathlib import Path

from drake_dex.modelgen.arm import arm_urdf
from drake_dex.modelgen.hand import hand_urdf
from drake_dex.objects import OBJECTS

TABLE_SDF = """<?xml version="1.0"?>
<sdf version="1.9">
<model name="table">
<link name="table_top">
<inertial><mass>20</mass><inertia><ixx>1</ixx><iyy>1</iyy><izz>1</izz><ixy>0</ixy><ixz>0</ixz><iyz>0</iyz></inertia></inertial>
<collision name="top"><pose>0 0 -0.025 0 0 0</pose><geometry><box><size>1.2 0.9 0.05</size></box></geometry></collision>
<visual name="top"><pose>0 0 -0.025 0 0 0</pose><geometry><box><size>1.2 0.9 0.05</size></box></geometry>
<material><diffuse>0.55 0.5 0.45 1</diffuse></material></visual>
</link>
</model>
</sdf>
"""


def generated_files() -> dict[str, str]:
    """Relative path under models/ -> file text, for every generated model file."""
    files = {
        "hand/dlr_hand_ii.urdf": hand_urdf(),
        "arm/iiwa14.urdf": arm_urdf(),
        "scenes/table.sdf": TABLE_SDF,
    }
    for name, spec in OBJECTS.items():
        files[f"objects/{name}.sdf"] = spec.sdf()
    return files


def write_all(models_dir: Path) -> list[Path]:
    """Writes the generated files and the objects' OBJ meshes; returns the paths written."""
    written = []
    for relative, text in generated_files().items():
        path = models_dir / relative
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
        written.append(path)
    for name, spec in OBJECTS.items():
        path = models_dir / "objects" / f"{name}.obj"
        spec.mesh().export(path)
        written.append(path)
    return written
