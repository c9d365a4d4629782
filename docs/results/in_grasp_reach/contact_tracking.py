"""Do the measured joint angles tell the tracker the episode's contact? The model tracker
with `contact_estimate` (each of its 32 particles with its own friction and contact
stiffness, drawn over the env's ranges) in the agent's env (8 copies, seeds 0-1, each
episode's physics randomised as in training; goals uniform), while the tactile sampling
planner (horizon 4, terminal cost, position cost 5, the heaviest particle) turns the object
for 2 s: the particles' mean friction and log-mean stiffness against the episode's, and the
same for the middle of the ranges (what a model without the estimate has). Writes
contact_tracking.json here.

    python docs/results/in_grasp_reach/contact_tracking.py   (5 minutes)
"""

from dataclasses import replace
from pathlib import Path

import numpy as np
from tqdm import tqdm

from drake_dex.io import write_json
from drake_dex.learning.agent import InHandAgent
from drake_dex.learning.inhand_env import InHandEnv
from drake_dex.learning.model_tracking import ModelTrackingConfig, model_env_config
from drake_dex.learning.predictive_sampling import PredictiveSampling, PredictiveSamplingConfig

HERE = Path(__file__).parent
STEPS = 40  # policy steps, 2 s
PLANNER = PredictiveSamplingConfig(
    horizon=4, terminal_cost=True, position_cost=5.0, tactile_estimate=True, tracked_particles=1
)


def main() -> None:
    config = InHandAgent.load("cuboid_dagger_tau_uniform").config.env
    tracking = ModelTrackingConfig(particles=32, estimate="heaviest", contact_estimate=True)
    uniform_goals = replace(config.curriculum, start_angle=np.pi, step=0.0)
    config = replace(
        config,
        num_copies=8,
        max_goals=1,
        curriculum=uniform_goals,
        model_tracking=True,
        tracking=tracking,
    )
    env = InHandEnv(config)
    r = config.randomization
    middle = InHandEnv(model_env_config(config, 1, mass_and_gains=True))
    middle.reset(seed=0)
    middle_log_stiffness = np.log(middle.copy_state(0).contact_stiffness)
    rows = []
    for seed in tqdm(range(2), desc="seeds"):
        env.reset(seed=seed)
        friction, stiffness = env.contact_parameters()
        planner = PredictiveSampling(env, PLANNER)
        ended = np.zeros(env.num_envs, bool)
        for _ in range(STEPS):
            batch = env.step(planner(None))
            ended |= batch.terminated | batch.truncated
        for k in range(env.num_envs):
            f, s = env.tracked_contact(k)
            rows.append(
                {
                    "seed": seed,
                    "copy": k,
                    "trial_ended": bool(ended[k]),
                    "friction": float(friction[k]),
                    "friction_estimate": float(f.mean()),
                    "friction_spread": float(f.std()),
                    "stiffness": float(stiffness[k]),
                    "stiffness_estimate": float(np.exp(np.log(s).mean())),
                }
            )
    kept = [row for row in rows if not row["trial_ended"]]
    true_f = np.array([row["friction"] for row in kept])
    est_f = np.array([row["friction_estimate"] for row in kept])
    true_k = np.log([row["stiffness"] for row in kept])
    est_k = np.log([row["stiffness_estimate"] for row in kept])
    summary = {
        "episodes": len(rows),
        "episodes_kept": len(kept),
        "steps": STEPS,
        "friction_error_mean": {
            "tracker": float(np.abs(est_f - true_f).mean()),
            "middle": float(np.abs(np.mean(r.friction) - true_f).mean()),
        },
        "friction_correlation": float(np.corrcoef(est_f, true_f)[0, 1]),
        "log_stiffness_error_mean": {
            "tracker": float(np.abs(est_k - true_k).mean()),
            "middle": float(np.abs(middle_log_stiffness - true_k).mean()),
        },
        "log_stiffness_correlation": float(np.corrcoef(est_k, true_k)[0, 1]),
        "rows": rows,
    }
    write_json(HERE / "contact_tracking.json", summary)
    print({key: value for key, value in summary.items() if key != "rows"})


if __name__ == "__main__":
    main()
