"""How much of the sampling teacher's label is noise: the spread of the actions that three
planners with their own noise give in the same state, each planning afresh, with the
cheapest sequence (elites 1, the distillation's teacher) and with the mean of the cheapest
4; over 16 states of one trial that the teacher itself drives. Writes label_noise.json here.

    python docs/results/cuboid_distill_ps8/label_noise.py
"""

import json
from dataclasses import replace
from pathlib import Path

import numpy as np

from drake_dex.learning.inhand_env import InHandEnv
from drake_dex.learning.predictive_sampling import PredictiveSampling
from drake_dex.learning.train_inhand import load_train_config

HERE = Path(__file__).parent
config = load_train_config(Path("models/agents/cuboid_distill_ps8/config.yaml"))
env = InHandEnv(replace(config.env, num_copies=1))
batch = env.reset(seed=7)
teacher = config.teacher_sampling()
driver = PredictiveSampling(env, replace(teacher, seed=1))
labels: dict[int, list[np.ndarray]] = {1: [], 4: []}
for step in range(16):
    for elites, group in labels.items():
        planners = [
            PredictiveSampling(env, replace(teacher, elites=elites, seed=1000 * step + s))
            for s in range(3)
        ]
        group.append(np.array([planner(batch.policy_obs)[0] for planner in planners]))
    batch = env.step(driver(batch.policy_obs).astype(np.float32))
summary = {
    "teacher": {k: v for k, v in vars(teacher).items() if k != "seed"},
    "states": 16,
    "planners_a_state": 3,
}
for elites, group in labels.items():
    summary[f"elites_{elites}"] = {
        # Summed over the 12 joints: the variance between the planners in one state ...
        "spread_in_a_state": float(np.mean([a.var(axis=0, ddof=1).sum() for a in group])),
        # ... and over all states' labels.
        "label_variance": float(np.concatenate(group).var(axis=0).sum()),
    }
(HERE / "label_noise.json").write_text(json.dumps(summary, indent=2) + "\n")
print(json.dumps(summary, indent=2))
