"""What a tactile planner step costs with its model at the env's step (1/60 s) and at
25 ms: the session-36 planner (`--sample-tactile-estimate`, 32 tracker particles, the
heaviest one's rollouts with the worse of two frictions, 4 gaits, horizon 8 with the
terminal cost, position cost 5, the 3 cm wall on the end offset) acting in 8 copies of the
evaluation env of cuboid_dagger_tau_uniform for `STEPS` policy steps after one warm-up step:
the wall time of the planner's calls and of the env's steps (the tracker's update is in the
env's step).

    python docs/results/in_grasp_reach/model_time_step/planner_step_time.py
"""

import json
import time
from pathlib import Path

from drake_dex.io import atomic_write
from drake_dex.learning.agent import InHandAgent
from drake_dex.learning.evaluation import evaluation_env_config
from drake_dex.learning.inhand_env import InHandEnv
from drake_dex.learning.model_tracking import ModelTrackingConfig
from drake_dex.learning.predictive_sampling import PredictiveSampling, PredictiveSamplingConfig

COPIES, STEPS, SEED = 8, 5, 0

agent = InHandAgent.load("cuboid_dagger_tau_uniform")
config = evaluation_env_config(agent, COPIES, SEED)
config.model_tracking, config.tracking = True, ModelTrackingConfig(particles=32)
config.grasps = str(agent.grasp_file(config.object))
env = InHandEnv(config)
env.set_estimator_state(agent.estimator.state_dict())
result = {"copies": COPIES, "steps": STEPS, "model_time_steps": {}}
for model_time_step in (0.0, 0.025):
    planner = PredictiveSampling(
        env,
        PredictiveSamplingConfig(
            horizon=8,
            terminal_cost=True,
            position_cost=5.0,
            gaits=4,
            tactile_estimate=True,
            tracked_particles=1,
            friction_starts=2,
            particle_cost="worst",
            offset_limit=0.03,
            offset_at_end=True,
            model_time_step=model_time_step,
        ),
    )
    batch = env.reset(seed=SEED)
    batch = env.step(planner(batch.policy_obs))  # warm-up
    planning = stepping = 0.0
    for _ in range(STEPS):
        start = time.perf_counter()
        actions = planner(batch.policy_obs)
        planned = time.perf_counter()
        batch = env.step(actions)
        planning += planned - start
        stepping += time.perf_counter() - planned
    name = str(model_time_step or config.time_step)
    result["model_time_steps"][name] = {
        "planner_s_per_copy_step": planning / (STEPS * COPIES),
        "env_s_per_copy_step": stepping / (STEPS * COPIES),
    }
    print(name, result["model_time_steps"][name])
env_step, coarse = (result["model_time_steps"][name] for name in (str(config.time_step), "0.025"))
result["planner_speedup"] = env_step["planner_s_per_copy_step"] / coarse["planner_s_per_copy_step"]
result["step_speedup"] = sum(env_step.values()) / sum(coarse.values())
print({k: v for k, v in result.items() if "speedup" in k})
atomic_write(
    Path(__file__).with_name("planner_step_time.json"),
    lambda file: json.dump(result, file, indent=2),
)
