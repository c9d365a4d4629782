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
