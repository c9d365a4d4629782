"""Measures the vision pose estimate on the evaluation objects resting on the table.

Each trial puts the object in a random stable resting pose (trimesh's quasi-static stable
poses, drawn by their probability, a random yaw and a random position near the camera's
target), renders the depth camera with noise, crops the object's points and registers the
model. Errors are measured modulo the object's symmetry group; an estimate counts as good
when its status is ok and its rotation error is at most 0.3 rad.

`perception_eval_command` backs `drake-dex perception eval --objects all --trials N --seed S
--json PATH`: it writes a JSON summary, a CSV with one row per trial and a PNG of the errors.
"""

import csv
import io
import json
import os
import tempfile
import time
from dataclasses import asdict, dataclass, field
from functools import cache
from pathlib import Path

import numpy as np
import trimesh
from matplotlib.figure import Figure
from pydrake.common.yaml import yaml_load_typed
from pydrake.math import RigidTransform, RollPitchYaw
from tqdm import tqdm

from drake_dex.objects import OBJECTS, evaluation_object_names, get_object
from drake_dex.perception.camera import CameraConfig, MakePerceptionScene
from drake_dex.perception.point_cloud import CropConfig, crop_object_points, normals_toward
from drake_dex.perception.registration import ModelCloud, RegistrationConfig, register
from drake_dex.perception.symmetry import object_symmetry_group, pose_error_modulo_symmetry

GOOD_ROTATION_ERROR = 0.3  # [rad] an estimate within this is usable (the within_0_3_rad)


@dataclass
class PlacementConfig:
    """Where the object is put on the table."""

    xy_half_range: float = 0.06  # [m] origin uniform in a square around the camera target


@dataclass
class PerceptionEvalConfig:
    """Everything a perception evaluation depends on (`sims/perception_eval.yaml`)."""

    camera: CameraConfig = field(default_factory=CameraConfig)
    crop: CropConfig = field(default_factory=CropConfig)
    registration: RegistrationConfig = field(default_factory=RegistrationConfig)
    placement: PlacementConfig = field(default_factory=PlacementConfig)


def load_perception_eval_config(path: str | Path) -> PerceptionEvalConfig:
    """Loads a config from YAML over the defaults; unknown fields are errors."""
    return yaml_load_typed(
        schema=PerceptionEvalConfig, filename=str(path), defaults=PerceptionEvalConfig()
    )


@dataclass
class TrialResult:
    """One estimate: the truth, the estimate and its errors (one CSV row)."""

    object: str
    trial: int
    ok: bool
    reason: str
    translation_err_m: float
    rotation_err_rad: float
    fitness: float
    inlier_rmse_m: float
    coverage: float
    num_points: int
    wall_s: float  # crop, normals, features, RANSAC, ICP and checks
    xyz_true: list[float]
    rpy_true: list[float]
    xyz_est: list[float]
    rpy_est: list[float]


@cache
def _stable_poses(name: str) -> tuple[np.ndarray, np.ndarray]:
    transforms, probabilities = trimesh.poses.compute_stable_poses(get_object(name).mesh())
    return transforms, probabilities / probabilities.sum()


def sample_resting_pose(
    name: str,
    rng: np.random.Generator,
    placement: PlacementConfig | None = None,
    *,
    center_xy: tuple[float, float] = (0.0, 0.0),
    table_height: float = 0.0,
) -> RigidTransform:
    """A random stable resting pose X_WO of a registered object on the table.

    Args:
        name: The object.
        rng: Source of the stable pose, the yaw and the position.
        placement: Range of the position.
        center_xy: Centre of the position range in the world (x, y) [m].
        table_height: World z of the table top.
    """
    placement = placement or PlacementConfig()
    transforms, probabilities = _stable_poses(name)
    X_RO = RigidTransform(transforms[rng.choice(len(probabilities), p=probabilities)])
    xy = np.asarray(center_xy) + rng.uniform(-1.0, 1.0, 2) * placement.xy_half_range
    X_WR = RigidTransform(RollPitchYaw(0.0, 0.0, rng.uniform(-np.pi, np.pi)), [*xy, table_height])
    return X_WR @ X_RO


def evaluate(
    objects: list[str],
    trials: int,
    seed: int,
    config: PerceptionEvalConfig | None = None,
    *,
    progress: bool = True,
) -> list[TrialResult]:
    """Runs `trials` estimates per object; trial k of an object is seeded by (seed, object, k).

    Args:
        objects: Registered object names.
        trials: Trials per object.
        seed: Seeds the poses and the depth noise.
        config: Camera, crop, registration and placement.
        progress: Show a tqdm progress bar.

    Returns:
        One result per trial, objects in the given order.
    """
    config = config or PerceptionEvalConfig()
    for name in objects:
        get_object(name)  # raises with the list of known objects
    center_xy = (config.camera.target_W[0], config.camera.target_W[1])
    results = []
    bar = tqdm(total=len(objects) * trials, desc="perception eval", disable=not progress)
    for name in objects:
        spec = get_object(name)
        scene = MakePerceptionScene(name, RigidTransform(), config.camera)
        context = scene.diagram.CreateDefaultContext()
        model = ModelCloud(spec.mesh(), config.registration)
        group = object_symmetry_group(spec)
        for trial in range(trials):
            rng = np.random.default_rng([seed, list(OBJECTS).index(name), trial])
            X_WO = sample_resting_pose(
                name,
                rng,
                config.placement,
                center_xy=center_xy,
                table_height=config.crop.table_height,
            )
            scene.set_object_pose(context, X_WO)
            scene.set_noise_seed(context, int(rng.integers(2**31)))
            cloud_W = scene.diagram.GetOutputPort("cloud_W").Eval(context).xyzs().T
            p_WC = scene.diagram.GetOutputPort("X_WC").Eval(context).translation()
            start = time.perf_counter()
            points = crop_object_points(cloud_W, config.crop)
            normals = normals_toward(points, p_WC, config.crop)
            estimate = register(
                model,
                points,
                normals,
                config.registration,
                p_WC=p_WC,
                table_height=config.crop.table_height,
            )
            wall_s = time.perf_counter() - start
            translation_err, rotation_err = pose_error_modulo_symmetry(
                X_WO, estimate.X_WO_hat, group
            )
            results.append(
                TrialResult(
                    object=name,
                    trial=trial,
                    ok=estimate.status,
                    reason=estimate.reason,
                    translation_err_m=translation_err,
                    rotation_err_rad=rotation_err,
                    fitness=estimate.fitness,
                    inlier_rmse_m=estimate.inlier_rmse,
                    coverage=estimate.coverage,
                    num_points=len(points),
                    wall_s=wall_s,
                    xyz_true=X_WO.translation().tolist(),
                    rpy_true=RollPitchYaw(X_WO.rotation()).vector().tolist(),
                    xyz_est=estimate.X_WO_hat.translation().tolist(),
                    rpy_est=RollPitchYaw(estimate.X_WO_hat.rotation()).vector().tolist(),
                )
            )
            bar.update()
    bar.close()
    return results


def summarize(results: list[TrialResult]) -> dict:
    """Metrics over a set of trials.

    Errors are the medians over the accepted estimates (status ok); `within_0_3_rad` is the
    fraction of all trials with an accepted estimate within 0.3 rad, so a rejected estimate
    counts as a miss; `false_accepts` counts accepted estimates beyond 0.3 rad.
    """
    accepted = [r for r in results if r.ok]
    good = [r for r in accepted if r.rotation_err_rad <= GOOD_ROTATION_ERROR]

    def median(values: list[float]) -> float | None:
        return float(np.median(values)) if values else None

    return {
        "trials": len(results),
        "accepted": len(accepted),
        "median_translation_err_m": median([r.translation_err_m for r in accepted]),
        "median_rotation_err_rad": median([r.rotation_err_rad for r in accepted]),
        "within_0_3_rad": len(good) / len(results) if results else None,
        "false_accepts": len(accepted) - len(good),
        "median_wall_s": median([r.wall_s for r in results]),
        "p90_wall_s": float(np.percentile([r.wall_s for r in results], 90)) if results else None,
    }


def _write_atomic(path: Path, data: bytes) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.NamedTemporaryFile(dir=path.parent, prefix=f".{path.name}.", delete=False) as f:
        f.write(data)
    os.chmod(f.name, 0o644)  # NamedTemporaryFile makes it private
    os.replace(f.name, path)


def _csv_bytes(results: list[TrialResult]) -> bytes:
    text = io.StringIO()
    writer = csv.DictWriter(text, fieldnames=list(asdict(results[0]))) if results else None
    if writer:
        writer.writeheader()
        for r in results:
            writer.writerow(asdict(r))
    return text.getvalue().encode()


def _png_bytes(results: list[TrialResult], per_object: dict[str, dict]) -> bytes:
    figure = Figure(figsize=(15, 4.5))
    ax_t, ax_r, ax_bars = figure.subplots(1, 3, width_ratios=[1, 1, 2])
    accepted = [r for r in results if r.ok]
    ax_t.hist([1e3 * r.translation_err_m for r in accepted], bins=30, color="tab:orange")
    ax_t.set(xlabel="translation error [mm]", ylabel="accepted estimates")
    rotation_deg = np.degrees([r.rotation_err_rad for r in accepted])
    top = max(25.0, float(rotation_deg.max(initial=0.0)))
    ax_r.hist(rotation_deg, bins=np.linspace(0.0, top, 50), color="tab:blue")
    ax_r.axvline(np.degrees(GOOD_ROTATION_ERROR), color="tab:red", ls="--", label="0.3 rad")
    ax_r.set(xlabel="rotation error modulo symmetry [deg]", ylabel="accepted estimates")
    ax_r.legend()
    names = list(per_object)
    x = np.arange(len(names))
    within = [per_object[n]["within_0_3_rad"] for n in names]
    ax_bars.bar(x - 0.2, within, 0.4, color="tab:blue", label="within 0.3 rad")
    ax_bars.set_xticks(x, names, rotation=60, ha="right")
    ax_bars.set(ylabel="fraction of trials", ylim=(0.0, 1.3))  # headroom for the legends
    ax_bars.legend(loc="upper left")
    ax_mm = ax_bars.twinx()
    translation_mm = [1e3 * (per_object[n]["median_translation_err_m"] or np.nan) for n in names]
    ax_mm.bar(x + 0.2, translation_mm, 0.4, color="tab:orange", label="median translation")
    ax_mm.set(
        ylabel="median translation error [mm]", ylim=(0.0, 1.3 * np.nanmax([1.0, *translation_mm]))
    )
    ax_mm.legend(loc="upper right")
    figure.tight_layout()
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=110)
    return buffer.getvalue()


def perception_eval_command(
    objects: list[str] | str,
    trials: int,
    seed: int,
    json_path: str | Path | None,
    out_dir: str | Path,
    *,
    config_path: str | Path | None = None,
    progress: bool = True,
) -> dict:
    """`drake-dex perception eval`: evaluate, then write JSON, CSV and PNG atomically.

    Args:
        objects: Object names, or "all" (the cuboid and the 13 evaluation objects).
        trials: Trials per object.
        seed: Seeds the poses and the noise.
        json_path: Summary JSON (default: out_dir/perception_eval.json).
        out_dir: Folder of the CSV (`perception_eval_trials.csv`) and PNG
            (`perception_eval.png`).
        config_path: A `PerceptionEvalConfig` YAML (default: the built-in defaults, which
            `sims/perception_eval.yaml` spells out).
        progress: Show a progress bar.

    Returns:
        The summary written to the JSON.
    """
    if objects == "all":
        objects = ["cuboid", *evaluation_object_names()]
    if trials < 1:
        raise ValueError(f"trials={trials} must be >= 1")
    config = load_perception_eval_config(config_path) if config_path else PerceptionEvalConfig()
    results = evaluate(list(objects), trials, seed, config, progress=progress)
    per_object = {
        name: summarize([r for r in results if r.object == name]) for name in dict.fromkeys(objects)
    }
    summary = {
        **summarize(results),
        "seed": seed,
        "trials_per_object": trials,
        "objects": list(per_object),
        "per_object": per_object,
        "config": asdict(config),
    }
    out_dir = Path(out_dir)
    json_path = Path(json_path) if json_path else out_dir / "perception_eval.json"
    _write_atomic(out_dir / "perception_eval_trials.csv", _csv_bytes(results))
    _write_atomic(out_dir / "perception_eval.png", _png_bytes(results, per_object))
    _write_atomic(json_path, (json.dumps(summary, indent=2) + "\n").encode())
    return summary
