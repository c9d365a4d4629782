"""Does the object's true pose lie within the model tracker's particles? Six env copies
with the default randomisation and a tracker of 32 particles (the tactile planner's
setting); 60 policy steps (3 s) of random joint-target moves (uniform, +-0.6 of the action
range). After every step, for each copy, the true X_HO against the particles the planner is
given (`tracked_particles`: the heaviest first, the rest resampled by weight and jittered):

- the estimate's position [m] and rotation [rad] error;
- the nearest particle's, and the nearer of the two a `--sample-tracked-particles 2`
  planner takes (the first and the last);
- the particles' spread (RMS distance from their mean);
- the truth's rank among the particles: the fraction of particles nearer their mean than the
  truth is. A filter whose particles are a fair sample of where the object may be puts the
  truth at a uniform rank (median 0.5); one that is too sure puts it at 1 (outside them all).

Each setting (SETTINGS) runs from the same seed and writes `particle_spread_<name>.json`:
the tracker's default jitter, the jitter doubled and halved, the joint angles' likelihood
twice and half as wide; and, to tell where the particles' bias comes from, the env's episode
physics collapsed to the middle the tracker simulates (mass, friction, gains, contact
stiffness: no model mismatch), the gains alone collapsed, the vision error of the start
removed, both of the physics and the vision error, and those two with no joint-angle noise
either (the model simulates what the env does). `after_clock_fix/*_resample_below_*.json`
were made at commit a8bd968 with a tracker option not kept (resampling only when the
particles' effective number fell to a half or a quarter of them: no better).

    python docs/results/in_grasp_reach/particle_spread/particle_spread_probe.py \
        --out-dir docs/results/in_grasp_reach/particle_spread/after_clock_fix [NAME ...]

`before_clock_fix/` holds the same settings run at commit 3b1a795, before the env's plant
updates were made independent of its clock's rounding (`InHandEnv._advance_to`): there a
model on its own clock could step once more or less than the env in a policy step.
"""

import argparse
import json
from dataclasses import replace
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from drake_dex.geometry import rotation_distance
from drake_dex.io import atomic_write
from drake_dex.learning.inhand_env import InHandEnv, InHandEnvConfig, RandomizationConfig
from drake_dex.learning.model_tracking import ModelTrackingConfig

COPIES, STEPS, SEED, PARTICLES = 6, 60, 0, 32
TRACKING = ModelTrackingConfig(particles=PARTICLES)
DEFAULT = RandomizationConfig()
MIDDLE_PHYSICS = replace(  # what the tracker's model simulates (`model_env_config`)
    DEFAULT,
    mass_scale=[1.0, 1.0],
    friction=[0.9, 0.9],
    gain_scale=[1.0, 1.0],
    contact_stiffness_scale=[1.0, 1.0],
)
SETTINGS = {  # name: (the tracker, the env's randomisation)
    "default_jitter": (TRACKING, DEFAULT),
    "doubled_jitter": (replace(TRACKING, rotation_noise=0.04, position_noise=0.002), DEFAULT),
    "halved_jitter": (replace(TRACKING, rotation_noise=0.01, position_noise=0.0005), DEFAULT),
    "doubled_joint_sigma": (replace(TRACKING, joint_sigma=0.02), DEFAULT),
    "halved_joint_sigma": (replace(TRACKING, joint_sigma=0.005), DEFAULT),
    "middle_physics": (TRACKING, MIDDLE_PHYSICS),
    "middle_gains": (TRACKING, replace(DEFAULT, gain_scale=[1.0, 1.0])),
    "no_vision_error": (TRACKING, replace(DEFAULT, initial_pose_noise=[0.0, 0.0])),
    "middle_physics_no_vision_error": (
        TRACKING,
        replace(MIDDLE_PHYSICS, initial_pose_noise=[0.0, 0.0]),
    ),
    "matched_model": (  # and no joint-angle noise: the model is the episode's env
        TRACKING,
        replace(MIDDLE_PHYSICS, initial_pose_noise=[0.0, 0.0], q_noise_std=0.0),
    ),
}


def one_step(X_HO_true: np.ndarray, X_HO_hat: np.ndarray, particles: np.ndarray) -> dict:
    """The step's measures for one copy (see the module docstring)."""
    p, p_true = particles[:, :3, 3], X_HO_true[:3, 3]
    position = np.linalg.norm(p - p_true, axis=1)
    rotation = rotation_distance(particles[:, :3, :3], X_HO_true[:3, :3])
    p_mean = p.mean(axis=0)
    R_mean = Rotation.from_matrix(particles[:, :3, :3]).mean().as_matrix()
    from_mean = np.linalg.norm(p - p_mean, axis=1)
    angle_from_mean = rotation_distance(particles[:, :3, :3], R_mean)
    truth_from_mean = np.linalg.norm(p_true - p_mean)
    truth_angle_from_mean = rotation_distance(X_HO_true[:3, :3], R_mean)
    two = [0, len(particles) - 1]
    return {
        "estimate_position_error": float(np.linalg.norm(X_HO_hat[:3, 3] - p_true)),
        "estimate_rotation_error": float(rotation_distance(X_HO_hat[:3, :3], X_HO_true[:3, :3])),
        "nearest_position_error": float(position.min()),
        "nearest_rotation_error": float(rotation.min()),
        "nearer_of_two_position_error": float(position[two].min()),
        "nearer_of_two_rotation_error": float(rotation[two].min()),
        "position_spread": float(np.sqrt(np.mean(from_mean**2))),
        "rotation_spread": float(np.sqrt(np.mean(angle_from_mean**2))),
        "position_rank": float(np.mean(from_mean < truth_from_mean)),
        "rotation_rank": float(np.mean(angle_from_mean < truth_angle_from_mean)),
    }


def probe(tracking: ModelTrackingConfig, randomization: RandomizationConfig) -> dict:
    env = InHandEnv(
        InHandEnvConfig(
            object="cuboid",
            grasps="models/grasps/cuboid_fingertips.npz",
            num_copies=COPIES,
            model_tracking=True,
            tracking=tracking,
            randomization=randomization,
        )
    )
    env.set_coupling(0.0)
    env.reset(seed=SEED)
    rng = np.random.default_rng(SEED)
    rows = []
    for step in range(1, STEPS + 1):
        batch = env.step(rng.uniform(-0.6, 0.6, (COPIES, 12)))
        X_HO_true = env.privileged_state()[0]
        X_HO_hat = env.estimated_state()[0]
        for k in range(COPIES):
            if batch.terminated[k] or batch.truncated[k]:
                continue  # the copy was reset: its particles start again
            rows.append(
                {"step": step, "copy": k}
                | one_step(X_HO_true[k], X_HO_hat[k], env.tracked_particles(k)[0])
            )
    env.close()
    keys = [key for key in rows[0] if key not in ("step", "copy")]
    summary = {key: float(np.median([row[key] for row in rows])) for key in keys}
    for key in ("position_rank", "rotation_rank"):
        ranks = np.array([row[key] for row in rows])
        summary[f"{key}_fraction_outside_all"] = float(np.mean(ranks == 1.0))
    return {
        "tracking": vars(tracking),
        "randomization": vars(randomization),
        "median": summary,
        "steps": rows,
    }


parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("--out-dir", type=Path, required=True)
parser.add_argument("names", nargs="*", help=f"of {list(SETTINGS)} (default: all)")
args = parser.parse_args()
for name in set(args.names) - set(SETTINGS):
    parser.error(f"unknown setting {name!r}; one of {list(SETTINGS)}")
for name in args.names or SETTINGS:
    result = probe(*SETTINGS[name])
    print(name, {key: round(value, 4) for key, value in result["median"].items()}, flush=True)
    atomic_write(
        args.out_dir / f"particle_spread_{name}.json",
        lambda file, result=result: json.dump(result, file),
    )
