"""Benchmarks: figures printed and written with `--json PATH`; never timed tests."""

from drake_dex.hold import HoldScenario, run_hold


def bench_sim(duration: float = 10.0) -> dict:
    """Palm-down hold of the cuboid, one process: simulated over wall seconds."""
    scenario = HoldScenario(duration=duration, contact_log_period=0.0)
    result = run_hold(scenario)
    return {
        "realtime_factor": result.realtime_factor,
        "time_step": result.time_step,
        "simulated_s": result.simulated_s,
        "wall_s": result.wall_s,
        "contact_model": scenario.station.contact_model,
        "discrete_contact_approximation": scenario.station.discrete_contact_approximation,
        "drift_m": result.drift_m,
    }


def bench_grasps(object_name: str = "cuboid", num_stable: int = 200, seed: int = 0, workers: int = 2) -> dict:
    """Stable grasps found by the planner and simulation (2 workers), and quality evals/s."""
    from drake_dex.planning.candidates import plan_candidate_set
    from drake_dex.planning.grasp_quality import measure_quality_throughput

    _, stats = plan_candidate_set(object_name, num_stable, seed, workers=workers)
    return {
        "stable_grasps": stats["stable_grasps"],
        "planned_grasps": stats["planned_grasps"],
        "stable_fraction": stats["stable_fraction"],
        "wall_s": stats["wall_s"],
        "workers": workers,
        "quality_evals_per_s": measure_quality_throughput(),
    }
