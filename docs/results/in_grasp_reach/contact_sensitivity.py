"""How much does one policy step depend on the contact? From a state of the agent's env
after 10 random steps (4 copies, seed 0), the same step (one random action) is simulated
with friction 0.7-1.1 and stiffness factors 0.5-2 (a 4 x 4 grid, in one plant): the largest
difference that friction makes (at a fixed stiffness) and that stiffness makes (at a fixed
friction) in the object's orientation, position and the joint angles after the step, four
times. Writes contact_sensitivity.json here.

    python docs/results/in_grasp_reach/contact_sensitivity.py   (1 minute)
"""

from dataclasses import replace
from pathlib import Path

import numpy as np

from drake_dex.geometry import rotation_distance
from drake_dex.io import write_json
from drake_dex.learning.agent import InHandAgent
from drake_dex.learning.inhand_env import InHandEnv

HERE = Path(__file__).parent
FRICTIONS = np.linspace(0.7, 1.1, 4)
STIFFNESS_FACTORS = np.geomspace(0.5, 2.0, 4)  # on the state's own stiffness


def spreads(X_HO: np.ndarray, q: np.ndarray, axis: int) -> dict[str, float]:
    """The largest difference along `axis` of the (friction, stiffness) grid from its second
    value, averaged over the other axis: rotation [rad], position [m], joint angle [rad]."""
    X, Q = np.moveaxis(X_HO, axis, 1), np.moveaxis(q, axis, 1)  # (other, varied, ...)
    rotation = [rotation_distance(X[i, :, :3, :3], X[i, 1, :3, :3]).max() for i in range(4)]
    position = [np.linalg.norm(X[i, :, :3, 3] - X[i, 1, :3, 3], axis=1).max() for i in range(4)]
    joints = [np.abs(Q[i] - Q[i, 1]).max() for i in range(4)]
    return {
        "rotation_rad": float(np.mean(rotation)),
        "position_m": float(np.mean(position)),
        "joint_rad": float(np.mean(joints)),
    }


def main() -> None:
    config = replace(
        InHandAgent.load("cuboid_dagger_tau_uniform").config.env, num_copies=16, max_goals=1
    )
    env = InHandEnv(config)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    states = []
    for k in range(4):
        for _ in range(10):
            env.step(rng.uniform(-0.3, 0.3, (16, 12)))
        state = env.copy_state(k)
        action = rng.uniform(-1, 1, 12)
        for j, (mu, factor) in enumerate(
            (mu, factor) for mu in FRICTIONS for factor in STIFFNESS_FACTORS
        ):
            stiffness = float(state.contact_stiffness * factor)
            env.set_copy_state(j, replace(state, friction=float(mu), contact_stiffness=stiffness))
        q_desired = np.tile(state.q_desired + config.action_scale * action, (16, 1))
        X_HO = env.simulate(q_desired, config.policy_period).reshape(4, 4, 4, 4)
        q = env.plant_state()[0].reshape(4, 4, 12)
        states.append(
            {
                "friction": spreads(X_HO, q, axis=0),
                "stiffness": spreads(X_HO, q, axis=1),
            }
        )
    summary = {
        "frictions": FRICTIONS.tolist(),
        "stiffness_factors": STIFFNESS_FACTORS.tolist(),
        "joint_noise_std_rad": config.randomization.q_noise_std,
        "states": states,
    }
    write_json(HERE / "contact_sensitivity.json", summary)
    for row in states:
        print(row)


if __name__ == "__main__":
    main()
