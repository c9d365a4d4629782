"""How much of a fresh-planning teacher's label is a function of the state: for each planner
setting, three planners with their own noise plan afresh (no warm start) in each of 32 states
(4 trials, every other step of the first 16, driven by the distillation's teacher); the spread
between them in a state is noise, the rest of the labels' variance is signal a student can
learn. Writes label_signal.json here.

    python docs/results/cuboid_fresh_teacher/label_signal.py
"""

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
from tqdm import tqdm

from drake_dex.learning.inhand_env import InHandEnv
from drake_dex.learning.predictive_sampling import PredictiveSampling
from drake_dex.learning.train_inhand import load_train_config

HERE = Path(__file__).parent
config = load_train_config(Path("models/agents/cuboid_distill_ps8/config.yaml"))
env = InHandEnv(replace(config.env, num_copies=4))
batch = env.reset(seed=7)
teacher = config.teacher_sampling()  # horizon 8, terminal cost, exact contact, elites 1
driver = PredictiveSampling(env, replace(teacher, seed=1))
variants = {
    f"knots_{knots}_elites_{elites}" + (f"_samples_{samples}" if samples != 16 else ""): replace(
        teacher, warm_start=False, knots=knots, elites=elites, samples=samples
    )
    for knots, elites, samples in [(0, 4, 16), (1, 1, 16), (1, 4, 16), (2, 4, 16), (1, 16, 64)]
}
planners = {
    name: [PredictiveSampling(env, replace(setting, seed=100 + s)) for s in range(3)]
    for name, setting in variants.items()
}
labels: dict[str, list[np.ndarray]] = {name: [] for name in variants}  # (3, copies, 12) each
for step in tqdm(range(16), desc="states"):
    if step % 2 == 0:
        for name, group in planners.items():
            labels[name].append(np.array([planner(batch.policy_obs) for planner in group]))
    batch = env.step(driver(batch.policy_obs).astype(np.float32))
summary = {
    "teacher": {k: v for k, v in vars(teacher).items() if k != "seed"},
    "states": 32,
    "planners_a_state": 3,
}
for name, group in labels.items():
    actions = np.concatenate([a.transpose(1, 0, 2) for a in group])  # (states, 3, 12)
    spread = float(actions.var(axis=1, ddof=1).sum(axis=-1).mean())
    variance = float(actions.reshape(-1, 12).var(axis=0).sum())
    summary[name] = {
        "setting": {
            k: getattr(variants[name], k) for k in ("warm_start", "knots", "elites", "samples")
        },
        # Summed over the 12 joints: the variance between the planners in one state ...
        "spread_in_a_state": spread,
        # ... over all labels, and the part of it that is between states (signal).
        "label_variance": variance,
        "signal_fraction": max(0.0, 1.0 - spread / variance),
        "mean_action_norm": float(np.linalg.norm(actions, axis=-1).mean()),
    }
(HERE / "label_signal.json").write_text(json.dumps(summary, indent=2) + "\n")
print(json.dumps(summary, indent=2))
