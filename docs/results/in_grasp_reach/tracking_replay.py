"""The model tracker on the sampling planner's motion, replayed with several settings.

The privileged cost-5 planner (0.4 s, terminal cost, true state) acts in the first trials
of `inhand reach --trials 128 --seed 0` (one env copy each) and its actions are recorded;
the same actions are then replayed from the same reset in an env whose estimate is the
model tracker's, once for each tracker setting. The env's physics and measurement noise
do not depend on the tracker, so every replay moves the object exactly as the planner
did, and the settings are compared on the same motion. Each copy is followed until its
trial ends (a drop or the 10 s). Writes `tracking_replay.csv` (per step, each setting's
median errors over the trials still held, and how many), `tracking_replay.json` (the
medians at 1, 3 and 10 s), `tracking_replay.png` and `tracking_replay_planner.npz` (the
planner's actions and the learned estimator's errors, which `--reuse-planner` replays).

    python docs/results/in_grasp_reach/tracking_replay.py [--trials 8] [--reuse-planner]
        [--settings NAME ...] [--planner-npz PATH] [--out DIR]
"""

import argparse
import warnings
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, replace
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from drake_dex.geometry import rotation_distance  # noqa: E402
from drake_dex.io import atomic_write, write_json, write_png, write_rows_csv  # noqa: E402
from drake_dex.learning.agent import InHandAgent  # noqa: E402
from drake_dex.learning.evaluation import evaluation_env_config, evaluation_trials  # noqa: E402
from drake_dex.learning.inhand_env import InHandEnv  # noqa: E402
from drake_dex.learning.model_tracking import PHYSICS, ModelTrackingConfig  # noqa: E402
from drake_dex.learning.predictive_sampling import (  # noqa: E402
    PredictiveSampling,
    PredictiveSamplingConfig,
)

AGENT = "cuboid_dagger_tau_uniform"
PLANNER = PredictiveSamplingConfig(horizon=8, terminal_cost=True, position_cost=5.0)
SETTINGS = {
    "default": ModelTrackingConfig(),
    "sigma_0.005": ModelTrackingConfig(joint_sigma=0.005),
    "sigma_0.02": ModelTrackingConfig(joint_sigma=0.02),
    "particles_32": ModelTrackingConfig(particles=32),
    "jitter_half": ModelTrackingConfig(rotation_noise=0.01, position_noise=0.0005),
    "jitter_none": ModelTrackingConfig(rotation_noise=0.0, position_noise=0.0),
    "heaviest": ModelTrackingConfig(estimate="heaviest"),
    "heaviest_32": ModelTrackingConfig(estimate="heaviest", particles=32),
    # Session 29: a position jitter nearer the tracker's real position error (12 mm at 3 s).
    "particles_32_position_2mm": ModelTrackingConfig(particles=32, position_noise=0.002),
    "particles_32_position_4mm": ModelTrackingConfig(particles=32, position_noise=0.004),
    # Session 44: the model taking the trial's own physics (privileged), a part at a time.
    "particles_32_trial_friction": ModelTrackingConfig(particles=32, trial_physics=["friction"]),
    "particles_32_trial_stiffness": ModelTrackingConfig(
        particles=32, trial_physics=["contact_stiffness"]
    ),
    "particles_32_trial_mass_gains": ModelTrackingConfig(
        particles=32, trial_physics=["mass", "gains"]
    ),
    "particles_32_trial_all": ModelTrackingConfig(particles=32, trial_physics=list(PHYSICS)),
}
ENV_CHANGES = {  # settings whose env differs in what is measured, not in how it moves
    "particles_32_no_joint_noise": {"q_noise_std": 0.0},
    "particles_32_no_vision_error": {"initial_pose_noise": [0.0, 0.0]},
    "particles_32_trial_all_no_noise": {"q_noise_std": 0.0, "initial_pose_noise": [0.0, 0.0]},
    "particles_32_no_vision_error_spread": {"initial_pose_noise": [0.0, 0.0]},
}
SETTINGS |= {
    "particles_32_no_joint_noise": SETTINGS["particles_32"],
    "particles_32_no_vision_error": SETTINGS["particles_32"],
    "particles_32_trial_all_no_noise": SETTINGS["particles_32_trial_all"],
    # the particles spread at the start as they are with the vision error, without it
    "particles_32_no_vision_error_spread": ModelTrackingConfig(
        particles=32, start_spread=[0.003, 0.03]
    ),
}
LEARNED = "learned"  # the agent's estimator, in the planner's own run
REPORT_TIMES = (1.0, 3.0, 10.0)  # [s]


def make_env(
    trials: int, tracking: ModelTrackingConfig | None, env_changes: dict | None = None
) -> tuple[InHandEnv, list]:
    """The replay's env; `env_changes`: `RandomizationConfig` fields set (the joints'
    measurement noise, the vision error of the start: what is measured, not the motion)."""
    agent = InHandAgent.load(AGENT)
    config = evaluation_env_config(agent, trials, 0, success_at_timeout=True)
    config.randomization = replace(config.randomization, **(env_changes or {}))
    config.grasps = str(agent.grasp_file(agent.object_name))
    if tracking is not None:
        config.model_tracking, config.tracking = True, tracking
    env = InHandEnv(config)
    env.set_estimator_state(agent.estimator.state_dict())
    env.set_coupling(0.0)
    _, scripted = evaluation_trials(agent, agent.object_name, 128, 0)
    env.set_trials(scripted[:trials])
    return env, scripted[:trials]


def errors(env: InHandEnv) -> tuple[np.ndarray, np.ndarray]:
    """Each copy's estimate's rotation [rad] and position [m] errors."""
    _, X_HO, _ = env.plant_state()
    X_hat, _, _ = env.estimated_state()
    rotation = rotation_distance(X_hat[:, :3, :3], X_HO[:, :3, :3])
    return rotation, np.linalg.norm(X_hat[:, :3, 3] - X_HO[:, :3, 3], axis=1)


def run(
    trials: int,
    seconds: float,
    tracking: ModelTrackingConfig | None,
    actions: np.ndarray | None,
    env_changes: dict | None = None,
) -> dict:
    """The planner's run (actions None: it acts, its actions are returned) or a replay of
    `actions` with `tracking` (and `env_changes`); per step, each copy's estimate errors
    until its trial ends."""
    env, _ = make_env(trials, tracking, env_changes)
    batch = env.reset(0)
    steps = int(round(seconds / env.config.policy_period))
    planner = PredictiveSampling(env, PLANNER) if actions is None else None
    recorded = np.zeros((steps, trials, 12))
    rotation, position = np.full((steps, trials), np.nan), np.full((steps, trials), np.nan)
    running = np.ones(trials, bool)
    for t in range(steps):
        recorded[t] = planner(batch.policy_obs) if actions is None else actions[t]
        batch = env.step(recorded[t])
        r, p = errors(env)
        ended = batch.terminated | batch.truncated
        rotation[t, running & ~ended], position[t, running & ~ended] = (
            r[running & ~ended],
            p[running & ~ended],
        )
        running &= ~ended
    return {"actions": recorded, "rotation": rotation, "position": position}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--trials", type=int, default=8)
    parser.add_argument("--seconds", type=float, default=10.0, help="of each trial followed")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument(
        "--reuse-planner",
        action="store_true",
        help="replay the planner's motion recorded by an earlier run in --out",
    )
    parser.add_argument(
        "--planner-npz",
        default=None,
        help="with --reuse-planner: the recorded motion (default: the one in --out)",
    )
    parser.add_argument(
        "--settings", nargs="+", choices=list(SETTINGS), default=list(SETTINGS), metavar="NAME"
    )
    parser.add_argument("--out", default=str(Path(__file__).parent / "tracking_replay"))
    args = parser.parse_args()
    out = Path(args.out)
    settings = {name: SETTINGS[name] for name in args.settings}
    # The motion every replay follows.
    planner_file = Path(args.planner_npz or out / "tracking_replay_planner.npz")
    if args.reuse_planner:
        planned = dict(np.load(planner_file))
        steps = int(round(args.seconds / 0.05))
        if planned["actions"].shape[:2] != (steps, args.trials):
            raise SystemExit(
                f"{planner_file} holds {planned['actions'].shape[:2]} (steps, trials), not "
                f"{(steps, args.trials)}: run without --reuse-planner"
            )
    else:
        planned = run(args.trials, args.seconds, None, None)
        atomic_write(planner_file, lambda f: np.savez(f, **planned), binary=True)
    names = [LEARNED, *settings]
    with ProcessPoolExecutor(args.workers) as pool:
        replays = list(
            pool.map(
                run,
                [args.trials] * len(settings),
                [args.seconds] * len(settings),
                list(settings.values()),
                [planned["actions"]] * len(settings),
                [ENV_CHANGES.get(name) for name in settings],
            )
        )
    results = dict(zip(names, [planned, *replays], strict=True))
    period = 0.05
    summary = {"trials": args.trials, "planner": asdict(PLANNER), "settings": {}}
    steps = len(planned["rotation"])
    rows = [{"time_s": round((t + 1) * period, 3)} for t in range(steps)]
    for name, result in results.items():
        held = np.isfinite(result["rotation"])
        with np.errstate(all="ignore"), warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # no trial held: nan
            rotation = np.nanmedian(result["rotation"], axis=1)
            position = np.nanmedian(result["position"], axis=1)
        for t, row in enumerate(rows):
            row[f"{name}_held"] = int(held[t].sum())
            row[f"{name}_rotation_rad"] = float(rotation[t])
            row[f"{name}_position_m"] = float(position[t])
        at = {}
        for time in (time for time in REPORT_TIMES if time <= args.seconds):
            t = int(round(time / period)) - 1
            at[f"{time:g}s"] = {
                "held_trials": int(held[t].sum()),
                "rotation_error_median_rad": float(rotation[t]),
                "position_error_median_m": float(position[t]),
            }
        summary["settings"][name] = {
            "tracking": asdict(settings[name]) if name in settings else None,
            "env_changes": ENV_CHANGES.get(name),
            "at": at,
            "rotation_error_median_rad_all_steps": float(np.nanmedian(result["rotation"])),
            "position_error_median_m_all_steps": float(np.nanmedian(result["position"])),
        }
    write_rows_csv(out / "tracking_replay.csv", rows)
    write_json(out / "tracking_replay.json", summary)
    figure, axes = plt.subplots(1, 2, figsize=(11, 4))
    time = [row["time_s"] for row in rows]
    for name in results:
        axes[0].plot(time, [row[f"{name}_rotation_rad"] for row in rows], label=name)
        axes[1].plot(time, [1000 * row[f"{name}_position_m"] for row in rows], label=name)
    axes[0].set(xlabel="time [s]", ylabel="median rotation error [rad]")
    axes[1].set(xlabel="time [s]", ylabel="median position error [mm]", yscale="log")
    axes[0].legend(fontsize=7)
    figure.suptitle(f"estimate errors on the planner's motion, {args.trials} trials (held)")
    figure.tight_layout()
    write_png(out / "tracking_replay.png", figure)
    for name, entry in summary["settings"].items():
        print(name, entry["at"])


if __name__ == "__main__":
    main()
