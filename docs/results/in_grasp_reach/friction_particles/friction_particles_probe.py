"""Does the model tracker's joint-angle likelihood tell the friction? Six env copies with
the default randomisation (friction drawn from [0.7, 1.1]) and a tracker of 32 particles with
`friction_particles`; 60 policy steps (3 s) of random joint-target moves (uniform, +-0.6 of
the action range); every 10 steps each copy's tracked friction (the particles' mean) against
the episode's, and at the end their correlation and mean error against the middle's.

    python docs/results/in_grasp_reach/friction_particles/friction_particles_probe.py
"""

import json
from pathlib import Path

import numpy as np

from drake_dex.io import atomic_write
from drake_dex.learning.inhand_env import InHandEnv, InHandEnvConfig
from drake_dex.learning.model_tracking import ModelTrackingConfig

COPIES, STEPS, SEED = 6, 60, 0

config = InHandEnvConfig(
    object="cuboid",
    grasps="models/grasps/cuboid_fingertips.npz",
    num_copies=COPIES,
    model_tracking=True,
    tracking=ModelTrackingConfig(particles=32, friction_particles=True),
)
env = InHandEnv(config)
env.set_coupling(0.0)
env.reset(seed=SEED)
rng = np.random.default_rng(SEED)
true = np.array([env.copy_state(k).friction for k in range(COPIES)])
middle = float(np.mean(config.randomization.friction))
rows = []
for step in range(1, STEPS + 1):
    batch = env.step(rng.uniform(-0.6, 0.6, (COPIES, 12)))
    assert not (batch.terminated | batch.truncated).any()
    if step % 10 == 0:
        estimate = env.friction_estimate()
        rows.append({"step": step, "estimate": estimate.tolist()})
        print(step, "true", np.round(true, 3), "tracked", np.round(estimate, 3))
result = {
    "true_friction": true.tolist(),
    "by_step": rows,
    "pearson_r": float(np.corrcoef(true, estimate)[0, 1]),
    "mean_abs_error": float(np.abs(estimate - true).mean()),
    "mean_abs_error_of_the_middle": float(np.abs(true - middle).mean()),
}
print({k: v for k, v in result.items() if k not in ("by_step",)})
atomic_write(
    Path(__file__).with_name("friction_particles_probe.json"),
    lambda file: json.dump(result, file, indent=2),
)
