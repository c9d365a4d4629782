"""Candidate grasp sets: plan, test in simulation, keep diverse grasps; in worker processes.

Work is split into batches with seeds derived from (seed, batch index); batches are
consumed in index order and the diversity filter runs in that order, so the result does
not depend on how many workers ran or in which order they finished.
"""

import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from tqdm import tqdm

from drake_dex.objects import ObjectSpec, get_object, random_primitive_object
from drake_dex.parallel import forkserver_context
from drake_dex.planning.grasp import Grasp, save_grasp_object
from drake_dex.planning.grasp_planner import (
    AnalyticalGraspPlanner,
    GraspPlannerConfig,
    _similar,
    check_object_fits_hand,
)
from drake_dex.planning.stability import StabilityConfig, StabilityTester


@dataclass
class CandidateSetConfig:
    """How a candidate set is made."""

    planner: GraspPlannerConfig = field(default_factory=GraspPlannerConfig)
    stability: StabilityConfig = field(default_factory=StabilityConfig)
    batch_size: int = 8  # candidates planned per batch
    samples_per_batch: int = 400  # sampling budget per batch
    max_batches: int = 200


_worker_state: dict = {}


def _init_worker(spec: ObjectSpec, config: CandidateSetConfig) -> None:
    _worker_state["planner"] = AnalyticalGraspPlanner(spec, config.planner)
    _worker_state["tester"] = StabilityTester(spec, config.stability)
    _worker_state["config"] = config


def _run_batch(args: tuple[int, int]) -> tuple[int, list[Grasp], dict]:
    seed, batch = args
    planner: AnalyticalGraspPlanner = _worker_state["planner"]
    tester: StabilityTester = _worker_state["tester"]
    config: CandidateSetConfig = _worker_state["config"]
    rng = np.random.default_rng([seed, batch])
    grasps, stats = planner.plan(config.batch_size, rng, max_samples=config.samples_per_batch)
    for g in grasps:
        result = tester.test(g)
        g.stable = result.stable
        g.extras.update(
            max_translation=result.max_translation,
            max_rotation=result.max_rotation,
            failed_phase=result.failed_phase,
        )
    return batch, grasps, stats


def plan_candidate_set(
    obj: str | ObjectSpec,
    num_stable: int,
    seed: int,
    config: CandidateSetConfig | None = None,
    workers: int = 2,
    progress: bool = True,
) -> tuple[list[Grasp], dict]:
    """Plans and tests grasps until `num_stable` diverse stable grasps are found.

    `obj` is a registered object's name or any ObjectSpec (primitives or meshes).

    Returns:
        (grasps, stats): every tested, diverse candidate (stable flag set; the stable ones
        number `num_stable` unless the batch budget ran out) and counts and timings.
    """
    config = config or CandidateSetConfig()
    if num_stable < 1:
        raise ValueError(f"num_stable={num_stable} must be >= 1")
    spec = get_object(obj) if isinstance(obj, str) else obj
    object_name = spec.name
    start = time.perf_counter()
    kept: list[Grasp] = []
    totals = {"samples": 0, "closed": 0}
    bar = tqdm(total=num_stable, desc=f"grasps {object_name}", unit="stable", disable=not progress)
    pending: dict[int, tuple[list[Grasp], dict]] = {}
    next_batch = 0

    def consume(grasps: list[Grasp], stats: dict) -> None:
        totals["samples"] += stats["samples"]
        totals["closed"] += stats["closed"]
        totals["geometry_errors"] = totals.get("geometry_errors", 0) + stats.get(
            "geometry_errors", 0
        )
        for g in grasps:
            if sum(k.stable for k in kept) >= num_stable:
                return
            if any(_similar(g, k, config.planner) for k in kept):
                continue
            kept.append(g)
            if g.stable:
                bar.update(1)

    if workers > 1:
        pool = forkserver_context().Pool(workers, initializer=_init_worker, initargs=(spec, config))
        results = pool.imap_unordered(_run_batch, ((seed, b) for b in range(config.max_batches)))
    else:
        _init_worker(spec, config)
        pool = None
        results = (_run_batch((seed, b)) for b in range(config.max_batches))
    try:
        for batch, grasps, stats in results:
            pending[batch] = (grasps, stats)
            while next_batch in pending:
                consume(*pending.pop(next_batch))
                next_batch += 1
            if sum(k.stable for k in kept) >= num_stable:
                break
    finally:
        if pool is not None:
            pool.terminate()
        bar.close()
    stable = sum(bool(g.stable) for g in kept)
    stats = {
        "object": object_name,
        "stable_grasps": stable,
        "planned_grasps": len(kept),
        "stable_fraction": stable / max(len(kept), 1),
        "samples": totals["samples"],
        "geometry_errors": totals.get("geometry_errors", 0),
        "batches": next_batch,
        "wall_s": time.perf_counter() - start,
        "workers": workers,
        "seed": seed,
    }
    return kept, stats


def shape_pool_object(seed: int, index: int) -> ObjectSpec:
    """Shape `index` of the pool `seed`: a random primitive named shape_<index>."""
    return random_primitive_object(np.random.default_rng([seed, index]), name=f"shape_{index:03d}")


def plan_shape_pool(
    num_shapes: int,
    num_stable: int,
    seed: int,
    out_dir: Path,
    workers: int = 2,
    progress: bool = True,
) -> list[dict]:
    """Candidate sets for a pool of random primitives (the shape agent's training objects).

    Writes `out_dir/shape_<i>.npz` with the object stored in the file (`save_grasp_object`)
    for every shape that gets at least one stable grasp; returns each shape's statistics
    (shapes the hand cannot hold are reported with the reason, not written).
    """
    if num_shapes < 1:
        raise ValueError(f"num_shapes={num_shapes} must be >= 1")
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    summary = []
    for index in tqdm(range(num_shapes), desc="shape pool", disable=not progress):
        spec = shape_pool_object(seed, index)
        try:
            check_object_fits_hand(spec)
        except ValueError as error:
            summary.append({"object": spec.name, "stable_grasps": 0, "skipped": str(error)})
            continue
        grasps, stats = plan_candidate_set(spec, num_stable, seed, workers=workers, progress=False)
        if stats["stable_grasps"] > 0:
            save_grasp_object(out_dir / f"{spec.name}.npz", grasps, spec, seed=seed)
        else:
            stats["skipped"] = "no stable grasp found"
        summary.append(stats)
    return summary
