"""How much of the model tracker's pose error the measured joint angles show.

1. Observability: in an env with one physics (every randomised range a point, the tracker's
   model the env's own, no measurement noise), 8 settled grasps (reset seeds 0-7) each take
   one policy step of random targets; three-particle trackers start at the true pose turned
   by an angle about a random axis, or shifted by a distance in a random direction, and the
   best particle's RMS joint misfit after the step (`ModelTracker.misfits`) is what that
   error moves the joints by, against the env's measurement noise (`q_noise_std`).
2. The replayed planner motion of `tracking_replay.py` (the privileged cost-5 planner's
   recorded actions on the first 8 of `inhand reach --trials 128 --seed 0`, replayed open
   loop in today's env), tracked by the tactile planner's tracker (32 particles): per step
   the best particle's misfit and the estimate's errors, and whether a large misfit comes
   before the error grows.

Writes `tracking_misfit/tracking_misfit.json`, `observability.csv`, `replay.csv` and
`tracking_misfit.png`.

    python docs/results/in_grasp_reach/tracking_misfit.py    (6 minutes)
"""

from dataclasses import replace
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from scipy.spatial.transform import Rotation  # noqa: E402
from tqdm import tqdm  # noqa: E402
from tracking_replay import errors, make_env  # noqa: E402

from drake_dex.io import write_json, write_png, write_rows_csv  # noqa: E402
from drake_dex.learning.inhand_env import (  # noqa: E402
    InHandEnv,
    InHandEnvConfig,
    RandomizationConfig,
)
from drake_dex.learning.model_tracking import ModelTracker, ModelTrackingConfig  # noqa: E402

HERE = Path(__file__).parent
OUT = HERE / "tracking_misfit"
ONE_PHYSICS = RandomizationConfig(
    mass_scale=[1.0, 1.0],
    friction=[0.9, 0.9],
    gain_scale=[1.0, 1.0],
    contact_stiffness_scale=[1.0, 1.0],
    q_noise_std=0.0,
    initial_pose_noise=[0.0, 0.0],
)
ANGLES = (0.0, 0.02, 0.05, 0.1, 0.2, 0.4)  # [rad]
SHIFTS = (0.0, 0.001, 0.002, 0.005, 0.01)  # [m]
GRASPS = 8
TRACKER = ModelTrackingConfig(particles=32)  # the tactile planner's
LEAD_STEPS = 10  # error growth read over the next 0.5 s


def observability() -> list[dict]:
    """The best particle's misfit after a step from poses off the true one by each error."""
    config = InHandEnvConfig(
        object="cuboid",
        grasps="models/grasps/cuboid_fingertips.npz",
        num_copies=1,
        randomization=ONE_PHYSICS,
    )
    still = ModelTrackingConfig(particles=3, rotation_noise=0.0, position_noise=0.0)
    model = InHandEnv(replace(config, num_copies=3))
    env = InHandEnv(config)
    env.set_coupling(0.0)
    rng = np.random.default_rng(0)
    errors_off = [("rotation_rad", a) for a in ANGLES] + [("position_m", s) for s in SHIFTS]
    rows = []
    for seed in tqdm(range(GRASPS), desc="grasps"):
        env.reset(seed=seed)
        _, X_HO, _ = env.plant_state()
        trackers = []
        for kind, size in errors_off:
            axis = rng.normal(size=3)
            axis /= np.linalg.norm(axis)
            X_off = X_HO[0].copy()
            if kind == "rotation_rad":
                X_off[:3, :3] = X_off[:3, :3] @ Rotation.from_rotvec(size * axis).as_matrix()
            else:
                X_off[:3, 3] += size * axis
            tracker = ModelTracker(model, 1, still)
            tracker.reset(0, X_off, position_std=0.0, rotation_std=0.0)
            trackers.append(tracker)
        start = env.copy_state(0)
        env.step(rng.uniform(-0.6, 0.6, (1, 12)))
        for (kind, size), tracker in zip(errors_off, trackers, strict=True):
            tracker.update(0, start, env.joint_targets()[0], env.measured_joint_angles()[0])
            rows.append(
                {
                    "grasp": seed,
                    "rotation_error_rad": size if kind == "rotation_rad" else 0.0,
                    "position_error_m": size if kind == "position_m" else 0.0,
                    "misfit_rad": tracker.misfits()[0],
                }
            )
    return rows


def replay() -> dict[str, np.ndarray]:
    """Per step and trial: the best particle's misfit and the estimate's errors (nan once
    the trial has ended)."""
    actions = np.load(HERE / "tracking_replay" / "tracking_replay_planner.npz")["actions"]
    steps, trials = actions.shape[:2]
    env, _ = make_env(trials, TRACKER)
    env.reset(0)
    out = {name: np.full((steps, trials), np.nan) for name in ("misfit", "rotation", "position")}
    running = np.ones(trials, bool)
    for t in tqdm(range(steps), desc="replay"):
        batch = env.step(actions[t])
        rotation, position = errors(env)
        running &= ~(batch.terminated | batch.truncated)
        out["misfit"][t, running] = env.tracked_misfits()[running]
        out["rotation"][t, running] = rotation[running]
        out["position"][t, running] = position[running]
    return out


def main() -> None:
    q_noise = RandomizationConfig().q_noise_std
    rows = observability()
    seen = {}
    for kind, column, other, sizes in (
        ("rotation_rad", "rotation_error_rad", "position_error_m", ANGLES),
        ("position_m", "position_error_m", "rotation_error_rad", SHIFTS),
    ):
        seen[kind] = {
            f"{size:g}": float(
                np.median([r["misfit_rad"] for r in rows if r[column] == size and r[other] == 0])
            )
            for size in sizes
        }
    tracked = replay()
    misfit, rotation = tracked["misfit"], tracked["rotation"]
    lead = np.isfinite(rotation[LEAD_STEPS:])  # held LEAD_STEPS later
    now, later = misfit[:-LEAD_STEPS][lead], rotation[LEAD_STEPS:][lead]
    growth = later - rotation[:-LEAD_STEPS][lead]
    large = now > TRACKER.joint_sigma
    summary = {
        "q_noise_std_rad": q_noise,
        "observability_misfit_median_rad": seen,
        "replay": {
            "trials": int(misfit.shape[1]),
            "tracker": {"particles": TRACKER.particles, "joint_sigma": TRACKER.joint_sigma},
            "misfit_percentiles_rad": dict(
                zip(
                    ("p10", "p50", "p90", "p99"),
                    np.nanpercentile(misfit, [10, 50, 90, 99]).tolist(),
                    strict=True,
                )
            ),
            "steps_misfit_over_joint_sigma": float(
                np.mean(misfit[np.isfinite(misfit)] > TRACKER.joint_sigma)
            ),
            "rotation_error_median_rad": float(np.nanmedian(rotation)),
            "position_error_median_m": float(np.nanmedian(tracked["position"])),
            "pearson_misfit_vs_rotation_growth_0.5s": float(np.corrcoef(now, growth)[0, 1]),
            "rotation_growth_0.5s_mean_rad": {
                "misfit_over_joint_sigma": float(growth[large].mean()) if large.any() else None,
                "otherwise": float(growth[~large].mean()),
                "steps_over": int(large.sum()),
            },
        },
    }
    OUT.mkdir(exist_ok=True)
    write_json(OUT / "tracking_misfit.json", summary)
    write_rows_csv(OUT / "observability.csv", rows)
    write_rows_csv(
        OUT / "replay.csv",
        [
            {"step": t, "trial": k, **{name: float(v[t, k]) for name, v in tracked.items()}}
            for t in range(misfit.shape[0])
            for k in range(misfit.shape[1])
            if np.isfinite(misfit[t, k])
        ],
    )
    figure, axes = plt.subplots(1, 3, figsize=(14, 4))
    axes[0].plot(ANGLES, [1000 * v for v in seen["rotation_rad"].values()], "o-")
    axes[0].axhline(1000 * q_noise, color="k", ls="--", label="measurement noise")
    axes[0].set(xlabel="orientation error [rad]", ylabel="joint misfit after a step [mrad]")
    axes[1].plot([1000 * s for s in SHIFTS], [1000 * v for v in seen["position_m"].values()], "o-")
    axes[1].axhline(1000 * q_noise, color="k", ls="--", label="measurement noise")
    axes[1].set(xlabel="position error [mm]", ylabel="joint misfit after a step [mrad]")
    axes[0].legend()
    axes[2].scatter(1000 * now, growth, s=4)
    axes[2].set(
        xlabel="best particle's misfit [mrad]",
        ylabel=f"rotation error growth over {LEAD_STEPS * 0.05:g} s [rad]",
    )
    figure.suptitle("what the measured joints show of the tracker's pose error")
    figure.tight_layout()
    write_png(OUT / "tracking_misfit.png", figure)
    print(summary)


if __name__ == "__main__":
    main()
