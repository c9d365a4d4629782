"""drake-dex: dextrous grasping and purely tactile in-hand manipulation with Drake.

Commands:
  demo                 the palm-down hand grasps and holds the cuboid; writes a Meshcat
                       HTML replay, a contact-force plot and CSV, and a summary
  bench sim            real-time factor of the palm-down hold (--json PATH)
  bench grasps         stable grasps of an object within the time budget, quality evals/s
  inhand train         train (or resume) the in-hand agent: PPO + ECRL estimator
  inhand export        write a run's checkpoint as models/agents/<name>/ (weights, log, curve)
  inhand eval          success, drop, time to goal vs holding still (--json PATH)
  inhand compare       several training runs' logs against environment steps in one PNG
  inhand fit-critic    refit an agent's critic to one-goal trials (what scoring asks)
  inhand fit-estimator refit an agent's tactile estimator to its own trials (DAgger rounds)
  inhand trace         the grip over trials step by step: wind-up, contact forces, slip
  bench scoring        200 grasps x 90 yaws scored by the critic, factored vs naive
  experiment strategies  All / Most Robust / Highest Scoring (+ move base) / Lowest Scoring
  experiment correlation v_s(0) against success rate, Pearson r
  perception eval      depth camera + FPFH/RANSAC/ICP pose estimates on resting objects
  bench env            policy steps per second over both cores, policy inference included
  bench model          planner rollouts' copy steps per second against copies per plant
  grasps plan          plan, simulate and store a candidate grasp set (.npz, PNG, HTML)
  models generate      rewrite the generated model files under models/
"""

import argparse
import json
import sys
from pathlib import Path

from drake_dex.io import jsonable, write_json


def _emit(result: dict, json_path: str | None) -> None:
    print(json.dumps(jsonable(result), indent=2))
    if json_path:
        write_json(json_path, result)


def _demo(args: argparse.Namespace) -> None:
    from drake_dex.demo import run_demo
    from drake_dex.hold import load_hold_scenario

    scenario = load_hold_scenario(Path(args.scenario) if args.scenario else None, args.overrides)
    summary = run_demo(Path(args.out), scenario)
    _emit(summary, args.json)
    print(f"wrote {args.out}/replay.html, contact_forces.png, contact_forces.csv, summary.json")


def _bench(args: argparse.Namespace) -> None:
    from drake_dex import bench

    if args.what == "sim":
        _emit(bench.bench_sim(duration=args.duration), args.json)
    elif args.what == "scoring":
        _emit(bench.bench_scoring(), args.json)
    elif args.what == "env":
        _emit(
            bench.bench_env(steps=args.steps, contact_approximation=args.contact_approximation),
            args.json,
        )
    elif args.what == "model":
        _emit(bench.bench_model(), args.json)
    elif args.what == "grasps":
        _emit(bench.bench_grasps(args.object, num_stable=args.num, seed=args.seed), args.json)


def _grasps(args: argparse.Namespace) -> None:
    from drake_dex.config_io import load_config
    from drake_dex.objects import ObjectSpec, Primitive, get_object
    from drake_dex.planning.candidates import (
        CandidateSetConfig,
        plan_candidate_set,
        plan_shape_pool,
    )

    if args.action == "pool":
        out = Path(args.out or "models/grasps/shapes")
        summary = plan_shape_pool(args.num_shapes, args.num, args.seed, out, args.workers)
        written = sum(1 for s in summary if "skipped" not in s)
        _emit({"shapes": summary, "written": written, "out": str(out)}, args.json)
        return
    from drake_dex.planning.grasp import save_grasps
    from drake_dex.planning.grasp_figures import grasps_meshcat_html, plot_grasps

    if args.mesh:
        name = args.object or Path(args.mesh).stem
        spec = ObjectSpec(name, [Primitive("mesh", [args.mesh_scale], file=args.mesh)])
    else:
        spec = get_object(args.object or "cuboid")
    config = load_config(CandidateSetConfig, args.config, None, "candidate set config")
    grasps, stats = plan_candidate_set(
        spec, args.num, args.seed, config=config, workers=args.workers
    )
    if not grasps:
        raise ValueError(f"no grasp found for {spec.name!r}: {stats}")
    out = Path(args.out or "out/grasps/cuboid.npz")
    save_grasps(out, grasps, metadata={"seed": args.seed, "command": " ".join(sys.argv)})
    stable = [g for g in grasps if g.stable]
    shown = sorted(stable or grasps, key=lambda g: -g.quality)[
        :: max(1, len(stable or grasps) // 8)
    ][:8]
    plot_grasps(spec, shown, out.with_suffix(".png"))
    grasps_meshcat_html(spec, shown, out.with_suffix(".html"))
    _emit(stats, args.json)
    print(f"wrote {out}, {out.with_suffix('.png')}, {out.with_suffix('.html')}")


def _inhand(args: argparse.Namespace) -> None:
    from drake_dex.learning.train_inhand import load_train_config, train_inhand

    if args.action == "train":
        _refuse_trial_flags(args)
        config = load_train_config(Path(args.config) if args.config else None, args.overrides)
        if args.ray:
            config.backend = "ray"
            config.ray_address = args.ray_address or ""
        result, _ = train_inhand(config, Path(args.run_dir))
        print(
            f"trained to iteration {result.iteration}, {result.env_steps} env steps "
            f"in {args.run_dir}"
        )
    elif args.action == "compare":
        from drake_dex.learning.agent import plot_training_runs

        runs = {}
        for item in args.runs or []:
            label, sep, path = item.partition("=")
            path = Path(path) if sep else Path(label)
            runs[label if sep else path.stem] = path / "progress.csv" if path.is_dir() else path
        missing = [str(p) for p in runs.values() if not p.is_file()]
        if not runs or missing:
            raise SystemExit(f"compare needs --runs LABEL=RUN_DIR_OR_CSV ...; missing: {missing}")
        print(plot_training_runs(runs, Path(args.out)))
    elif args.action == "fit-critic":
        from drake_dex.scoring.critic_fit import refit_agent

        _emit(
            refit_agent(
                args.agent,
                _out_agent_folder(args),
                args.trials,
                args.seed,
                _trial_options(args),
                trials_file=Path(args.trials_file) if args.trials_file else None,
                success_at_timeout=args.success_at_tau,
                stop_angle=args.stop_angle,
            ),
            args.json,
        )
    elif args.action == "fit-estimator":
        from drake_dex.learning.estimator_refit import EstimatorRefitOptions, refit_estimator

        options = EstimatorRefitOptions(
            rounds=args.rounds,
            trials=args.trials,
            epochs=args.epochs,
            goal_angles=tuple(args.goal_angles) if args.goal_angles else None,
            success_at_timeout=args.success_at_tau,
            stop_angle=args.stop_angle,
            policy=args.policy,
            predictive_sampling=_sampling_config(args),
        )
        _emit(
            refit_estimator(
                args.agent,
                _out_agent_folder(args),
                args.seed,
                options,
                _trial_options(args),
            ),
            args.json,
        )
    elif args.action == "trace":
        _inhand_trace(args)
    elif args.action == "reach":
        from drake_dex.io import write_rows_csv
        from drake_dex.learning.in_grasp_reach import ReachConfig
        from drake_dex.learning.reach_evaluation import reach_trials
        from drake_dex.learning.reach_following import ReachFollowingConfig

        summary, rows = reach_trials(
            args.agent,
            args.trials,
            args.seed,
            tuple(args.goal_angles) if args.goal_angles else None,
            ReachConfig(contacts=args.reach_contacts),
            workers=args.workers,
            follow=_trial_options(args) if args.follow else None,
            following=ReachFollowingConfig(squeeze_gain=args.follow_squeeze_gain),
            sample=_trial_options(args) if args.sample else None,
            sampling=_sampling_config(args),
            first_trials=args.first_trials,
        )
        if args.trials_csv:
            write_rows_csv(args.trials_csv, rows)
        _emit(summary, args.json)
    elif args.action == "paired":
        from drake_dex.learning.paired import format_paired, paired_comparison

        if not args.trials_csvs:
            raise SystemExit("paired needs --trials-csvs NEW.csv PARENT.csv")
        pairs = [(Path(new), Path(parent)) for new, parent in args.trials_csvs]
        result = paired_comparison(pairs, columns=args.columns, allow_subset=args.subset)
        print(format_paired(result))
        if args.json:
            write_json(args.json, result)
    elif args.action == "export":
        from drake_dex.assets import models_dir
        from drake_dex.learning.agent import export_agent

        print(export_agent(Path(args.run_dir), models_dir() / "agents" / args.agent))
    else:
        from drake_dex.learning.evaluation import evaluate_agent
        from drake_dex.learning.in_grasp import InGraspConfig

        _emit(
            evaluate_agent(
                args.agent,
                args.trials,
                args.seed,
                _trial_options(args),
                args.object,
                tuple(args.goal_angles) if args.goal_angles else None,
                args.in_grasp_baseline,
                args.success_at_tau,
                InGraspConfig(
                    squeeze_gain=args.in_grasp_squeeze_gain, hold_angle=args.in_grasp_hold_angle
                ),
                args.stop_angle,
                Path(args.trials_csv) if args.trials_csv else None,
            ),
            args.json,
        )


def _inhand_trace(args: argparse.Namespace) -> None:
    """`inhand trace`: CSV, PNG and JSON of the grip over trials."""
    from dataclasses import asdict

    from drake_dex.io import write_text
    from drake_dex.learning.in_grasp import InGraspConfig
    from drake_dex.learning.reach_following import ReachFollowingConfig
    from drake_dex.learning.replay import TrialReplay
    from drake_dex.learning.trace import trace_trials, write_trace
    from drake_dex.scoring.experiments import protocol_name

    goal_angles = tuple(args.goal_angles) if args.goal_angles else None
    replay = TrialReplay() if args.replay else None
    sampling, env_overrides = _sampling_config(args), _env_overrides(args)
    trace = trace_trials(
        args.agent,
        args.trials,
        args.seed,
        goal_angles,
        args.policy,
        args.success_at_tau,
        InGraspConfig(squeeze_gain=args.in_grasp_squeeze_gain, hold_angle=args.in_grasp_hold_angle),
        args.stop_angle,
        replay=replay,
        reach_following=ReachFollowingConfig(squeeze_gain=args.follow_squeeze_gain),
        predictive_sampling=sampling,
        env_overrides=env_overrides,
    )
    goals = "uniform goals" if goal_angles is None else f"goals {goal_angles} rad away"
    judged = "judged at tau" if args.success_at_tau else "judged at the first entry"
    stop = f", stop at {args.stop_angle} rad" if args.stop_angle else ""
    title = f"{args.agent}, {args.policy}{stop}, {args.trials} trials, {goals}, {judged}"
    out_dir = Path(args.out_dir or f"traces/{Path(args.agent).name}")
    metadata = {
        "agent": args.agent,
        "policy": args.policy,
        "stop_angle": args.stop_angle,
        "follow_squeeze_gain": args.follow_squeeze_gain,
        "sampling_config": asdict(sampling),
        **env_overrides.summary(),
        "seed": args.seed,
        "goals": "uniform" if goal_angles is None else list(goal_angles),
        "protocol": protocol_name(args.success_at_tau),
    }
    files, summary = write_trace(trace, out_dir, title, metadata)
    if replay is not None:
        files["replay"] = write_text(out_dir / "replay.html", replay.html())
    _emit(summary | {"files": {k: str(v) for k, v in files.items()}}, args.json)


# The `inhand` flags that `train` reads; it takes everything else from --config and --overrides.
_TRAIN_DESTS = frozenset(
    {"action", "config", "overrides", "run_dir", "ray", "ray_address", "func", "inhand_parser"}
)


def _refuse_trial_flags(args: argparse.Namespace) -> None:
    """An error naming every `inhand` flag set away from its default that `train` does not read
    (the trial, planner and tracker flags the actions share one parser with)."""
    defaults = vars(args.inhand_parser.parse_args(["train"]))
    unread = [
        "--" + dest.replace("_", "-")
        for dest, default in defaults.items()
        if dest not in _TRAIN_DESTS and getattr(args, dest) != default
    ]
    if unread:
        raise ValueError(
            f"train does not read {', '.join(unread)}: it takes its settings from --config "
            "and --overrides (e.g. env.randomization.initial_pose_noise, env.model_tracking)"
        )


def _sampling_config(args: argparse.Namespace):
    """The sampling planner's settings from `--sample-sequences`, `--sample-horizon`,
    `--sample-terminal-cost`, `--sample-exact-contact`, `--sample-exact-friction`,
    `--sample-friction-estimate`, `--sample-tactile-estimate`, `--sample-middle-physics`,
    `--sample-elites`, `--sample-no-warm-start`, `--sample-knots`, `--sample-gaits`,
    `--sample-noise`, `--sample-position-cost`, `--sample-offset-limit`,
    `--sample-offset-limit-cost`, `--sample-offset-at-end`, `--sample-tracked-particles`
    (which needs `--model-tracking`), `--sample-friction-starts`, `--sample-stiffness-starts`,
    `--sample-particle-cost` and `--sample-model-time-step`."""
    from drake_dex.learning.predictive_sampling import PredictiveSamplingConfig

    if args.sample_tracked_particles is not None and not args.model_tracking:
        raise ValueError("--sample-tracked-particles set without --model-tracking")
    given = {
        "samples": args.sample_sequences,
        "horizon": args.sample_horizon,
        "elites": args.sample_elites,
        "knots": args.sample_knots,
        "gaits": args.sample_gaits,
        "noise": args.sample_noise,
        "position_cost": args.sample_position_cost,
        "offset_limit": args.sample_offset_limit,
        "offset_limit_cost": args.sample_offset_limit_cost,
        "tracked_particles": args.sample_tracked_particles,
        "particle_cost": args.sample_particle_cost,
        "friction_starts": args.sample_friction_starts,
        "stiffness_starts": args.sample_stiffness_starts,
        "model_time_step": args.sample_model_time_step,
    }
    return PredictiveSamplingConfig(
        **{name: value for name, value in given.items() if value is not None},
        terminal_cost=args.sample_terminal_cost,
        offset_at_end=args.sample_offset_at_end,
        exact_contact=args.sample_exact_contact,
        exact_friction=args.sample_exact_friction,
        friction_estimate=args.sample_friction_estimate,
        tactile_estimate=args.sample_tactile_estimate,
        middle_physics=args.sample_middle_physics,
        warm_start=not args.sample_no_warm_start,
    )


def _out_agent_folder(args: argparse.Namespace) -> Path:
    """models/agents/<--out-agent> of a refit; an error if it is not given."""
    from drake_dex.assets import models_dir

    if not args.out_agent:
        raise ValueError(f"{args.action} needs --out-agent NAME (a new models/agents/NAME)")
    return models_dir() / "agents" / args.out_agent


def _trial_options(args: argparse.Namespace):
    from drake_dex.learning.evaluation import TrialRunOptions

    return TrialRunOptions(
        workers=args.workers,
        backend="ray" if args.ray else "processes",
        ray_address=args.ray_address,
        chunk_cache=args.chunk_cache,
        env_overrides=_env_overrides(args),
        **({"chunk_size": args.chunk_size} if args.chunk_size is not None else {}),
    )


def _env_overrides(args: argparse.Namespace):
    """The trials' TrialEnvOverrides from `--model-tracking` (and its `--tracking-*` flags),
    `--vision-noise M RAD` and `--contact-approximation` (each absent: the agent's env's)."""
    from drake_dex.learning.evaluation import TrialEnvOverrides

    return TrialEnvOverrides(
        model_tracking=_model_tracking(args),
        vision_noise=tuple(args.vision_noise) if args.vision_noise else None,
        contact_approximation=args.contact_approximation,
    )


# The ModelTrackingConfig fields with a `--tracking-<field>` flag (argparse dest tracking_<field>).
_TRACKING_FIELDS = (
    "particles",
    "estimate",
    "rotation_noise",
    "position_noise",
    "friction_particles",
    "friction_noise",
    "start_spread",
)


def _model_tracking(args: argparse.Namespace):
    """The model tracker's settings from `--model-tracking` and its `--tracking-*` flags
    (`_TRACKING_FIELDS`), or None (the learned estimator)."""
    from drake_dex.learning.model_tracking import ModelTrackingConfig

    given = {name: getattr(args, f"tracking_{name}") for name in _TRACKING_FIELDS}
    given = {name: value for name, value in given.items() if value is not None}
    if not args.model_tracking:
        if given:
            named = ", ".join(f"--tracking-{name.replace('_', '-')}" for name in given)
            raise ValueError(f"{named} set without --model-tracking")
        return None
    return ModelTrackingConfig(**given)


def _add_parallel_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--workers", type=int, default=2, help="worker processes (trials)")
    parser.add_argument(
        "--chunk-size",
        type=int,
        default=None,
        help="trials a chunk, run in one env from the chunk's seed (TrialRunOptions.chunk_size, "
        "default 32); it fixes the outcomes, the workers do not",
    )
    parser.add_argument(
        "--ray", action="store_true", help='run the workers on Ray (pip install "drake-dex[ray]")'
    )
    parser.add_argument(
        "--ray-address", default=None, help="Ray cluster address (default: RAY_ADDRESS or local)"
    )
    parser.add_argument(
        "--chunk-cache",
        default=None,
        metavar="DIR",
        help="keep each finished chunk of trials in DIR and reuse it: a killed run given the "
        "same DIR resumes where it stopped (a chunk run by other code is not reused)",
    )
    parser.add_argument(
        "--vision-noise",
        type=float,
        nargs=2,
        default=None,
        metavar=("M", "RAD"),
        help="the vision error of each trial's start (position std per coordinate, rotation "
        "std; TrialEnvOverrides.vision_noise, default the env's 0.003 0.03; 0 0: the true pose)",
    )
    parser.add_argument(
        "--contact-approximation",
        default=None,
        help="sap, lagged or similar: the plant's discrete contact approximation in every "
        "trial, the env's and its planner's and tracker's models (TrialEnvOverrides."
        "contact_approximation; default the agent's env's, sap for every committed agent)",
    )
    parser.add_argument(
        "--model-tracking",
        action="store_true",
        help="the trials' tactile estimate is a particle filter that uses the simulator as its "
        "model (InHandEnvConfig.model_tracking), not the agent's learned estimator",
    )
    parser.add_argument(
        "--tracking-particles",
        type=int,
        default=None,
        help="with --model-tracking: its particles (ModelTrackingConfig.particles, default 16)",
    )
    parser.add_argument(
        "--tracking-estimate",
        choices=["mean", "heaviest"],
        default=None,
        help="with --model-tracking: the particles' weighted mean (default) or the heaviest",
    )
    parser.add_argument(
        "--tracking-rotation-noise",
        type=float,
        default=None,
        metavar="RAD",
        help="with --model-tracking: a particle's jitter a step about each axis "
        "(ModelTrackingConfig.rotation_noise, default 0.02)",
    )
    parser.add_argument(
        "--tracking-position-noise",
        type=float,
        default=None,
        metavar="M",
        help="with --model-tracking: a particle's jitter a step along each coordinate "
        "(ModelTrackingConfig.position_noise, default 0.001)",
    )
    parser.add_argument(
        "--tracking-friction-particles",
        action="store_true",
        default=None,
        help="with --model-tracking: each particle carries a friction coefficient over the "
        "env's range, resampled with its pose (ModelTrackingConfig.friction_particles); "
        "--sample-tracked-particles rollouts then take each particle's own",
    )
    parser.add_argument(
        "--tracking-friction-noise",
        type=float,
        default=None,
        help="with --tracking-friction-particles: a particle's friction jitter a step "
        "(ModelTrackingConfig.friction_noise, default 0.01)",
    )
    parser.add_argument(
        "--tracking-start-spread",
        type=float,
        nargs=2,
        default=None,
        metavar=("M", "RAD"),
        help="with --model-tracking: the particles' spread about a trial's start estimate "
        "(ModelTrackingConfig.start_spread; default the vision noise, so with --vision-noise "
        "0 0 they all start at the true pose)",
    )


def _experiment(args: argparse.Namespace) -> None:
    from drake_dex.scoring import experiments

    if args.kind == "strategies":
        from drake_dex.objects import evaluation_object_names

        objects = evaluation_object_names() if args.objects == "all" else args.objects.split(",")
        result = experiments.strategies_experiment(
            args.agent,
            objects,
            args.trials,
            args.seed,
            Path(args.out),
            _trial_options(args),
            success_at_tau=args.success_at_tau,
            stop_angle=args.stop_angle,
        )
        keys = (
            "agent",
            "objects",
            "trials",
            "protocol",
            "stop_angle",
            "strategies",
            "paired_differences",
        )
        _emit(
            {k: result[k] for k in keys},
            args.json,
        )
    else:
        result = experiments.correlation_experiment(
            args.agent,
            args.object,
            args.seed,
            Path(args.out),
            pairs=args.pairs,
            repeats=args.repeats,
            options=_trial_options(args),
            goals=args.goals,
            success_at_tau=args.success_at_tau,
            stop_angle=args.stop_angle,
        )
        keys = ("goals", "protocol", "stop_angle", "pearson_r", "pearson_ci95", "pairs", "repeats")
        _emit({k: result[k] for k in keys}, args.json)


def _perception(args: argparse.Namespace) -> None:
    from drake_dex.perception.evaluation import perception_eval_command

    objects = args.objects if args.objects == "all" else args.objects.split(",")
    summary = perception_eval_command(
        objects, args.trials, args.seed, args.json, args.out, config_path=args.config
    )
    _emit(summary, None)


def _models(args: argparse.Namespace) -> None:
    from drake_dex.assets import models_dir
    from drake_dex.modelgen.write_all import write_all

    for path in write_all(models_dir()):
        print(path)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="drake-dex", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    sub = parser.add_subparsers(dest="command", required=True)

    demo = sub.add_parser("demo", help="grasp and hold the cuboid palm-down")
    demo.add_argument(
        "--scenario",
        default="sims/hold_cuboid.yaml" if Path("sims/hold_cuboid.yaml").is_file() else None,
        help="HoldScenario YAML (default: sims/hold_cuboid.yaml when present)",
    )
    demo.add_argument("--overrides", default=None, help="YAML text applied after the file")
    demo.add_argument("--out", default="out/demo", help="output folder")
    demo.add_argument("--json", default=None, help="also write the summary here")
    demo.set_defaults(func=_demo)

    bench = sub.add_parser("bench", help="benchmarks")
    bench.add_argument("what", choices=["sim", "grasps", "env", "model", "scoring"])
    bench.add_argument("--steps", type=int, default=100, help="policy steps per env (env)")
    bench.add_argument("--duration", type=float, default=10.0, help="simulated seconds (sim)")
    bench.add_argument("--object", default="cuboid", help="object (grasps)")
    bench.add_argument("--num", type=int, default=200, help="stable grasps wanted (grasps)")
    bench.add_argument("--seed", type=int, default=0)
    bench.add_argument(
        "--contact-approximation",
        default=None,
        help="env: sap, lagged or similar, the env's plant's discrete contact approximation "
        "(default the training config's)",
    )
    bench.add_argument("--json", default=None, help="write the figures here")
    bench.set_defaults(func=_bench)

    grasps = sub.add_parser("grasps", help="candidate grasp sets")
    grasps.add_argument("action", choices=["plan", "pool"], help="pool: random-primitive sets")
    grasps.add_argument(
        "--object", default=None, help="registered object name (default cuboid), or the mesh's"
    )
    grasps.add_argument(
        "--mesh", default=None, help="plan for this watertight mesh file instead (OBJ, STL, ...)"
    )
    grasps.add_argument("--mesh-scale", type=float, default=1.0, help="mesh units to metres")
    grasps.add_argument("--num", type=int, default=200, help="stable grasps wanted")
    grasps.add_argument("--seed", type=int, default=0)
    grasps.add_argument(
        "--config", default=None, help="CandidateSetConfig YAML (plan), e.g. sims/grasps_*.yaml"
    )
    grasps.add_argument("--workers", type=int, default=2, help="worker processes")
    grasps.add_argument(
        "--num-shapes", type=int, default=16, help="random primitives in the pool (pool)"
    )
    grasps.add_argument(
        "--out",
        default=None,
        help=".npz path, PNG/HTML beside it (plan: out/grasps/cuboid.npz); folder (pool: "
        "models/grasps/shapes)",
    )
    grasps.add_argument("--json", default=None, help="also write the statistics here")
    grasps.set_defaults(func=_grasps)

    inhand = sub.add_parser("inhand", help="the tactile in-hand agent")
    inhand.add_argument(
        "action",
        choices=[
            "train",
            "export",
            "eval",
            "compare",
            "fit-critic",
            "fit-estimator",
            "trace",
            "reach",
            "paired",
        ],
    )
    inhand.add_argument(
        "--trials-csvs",
        nargs=2,
        action="append",
        metavar=("NEW", "PARENT"),
        help="paired: two --trials-csv files of the same trials (sign test on the discordant); "
        "repeated, the pairs (other seeds) pool their trials into one test",
    )
    inhand.add_argument(
        "--columns",
        default="agent",
        help="paired: the policy's column group in both files (agent, hold_still, "
        "agent_at_tau, sampled, ...)",
    )
    inhand.add_argument(
        "--runs", nargs="+", help="LABEL=RUN_DIR or LABEL=progress.csv, one per run (compare)"
    )
    inhand.add_argument(
        "--agent", default="cuboid", help="agent name under models/agents (export, eval)"
    )
    inhand.add_argument(
        "--trials",
        type=int,
        default=200,
        help="eval, trace, reach: trials (trace: at most 64); fit-critic: trials per goal set; "
        "fit-estimator: trials per round",
    )
    inhand.add_argument(
        "--rounds", type=int, default=3, help="fit-estimator: rounds of trials and fits"
    )
    inhand.add_argument(
        "--epochs",
        type=int,
        default=4,
        help="fit-estimator: passes over all rounds' sequences after each round",
    )
    inhand.add_argument(
        "--policy",
        default="agent",
        choices=[
            "agent",
            "hold-still",
            "in-grasp",
            "in-grasp-estimate",
            "reach-following",
            "predictive-sampling",
        ],
        help="trace, fit-estimator: who acts (the agent, holding the grasp's targets, the "
        "scripted rotation on the true pose or on the tactile estimate, the reach follower or "
        "the sampling planner, with the --sample-* settings)",
    )
    inhand.add_argument(
        "--out-dir", default=None, help="trace: CSV, PNG and JSON here (default traces/AGENT)"
    )
    inhand.add_argument(
        "--reach-contacts",
        choices=["slide", "fixed"],
        default="slide",
        help="reach: contacts may roll and slide over the object, or stay where they touch",
    )
    inhand.add_argument(
        "--follow",
        action="store_true",
        help="reach: also run the reach follower in simulation on the same trials (followed_*): "
        "the privileged policy that tracks the walk's waypoints, contacts rolling and sliding",
    )
    inhand.add_argument(
        "--sample",
        action="store_true",
        help="reach: also run the sampling planner in simulation on the same trials (sampled_*): "
        "the privileged policy that rolls out 16 action sequences (of 0.2 s by default) in a "
        "copy of the simulation every step and acts with the best",
    )
    inhand.add_argument(
        "--sample-sequences",
        type=int,
        default=None,
        help="reach --sample, trace --policy predictive-sampling: action sequences rolled out a "
        "step (PredictiveSamplingConfig.samples, default 16)",
    )
    inhand.add_argument(
        "--sample-horizon",
        type=int,
        default=None,
        help="reach --sample, trace --policy predictive-sampling: policy steps a rollout "
        "(PredictiveSamplingConfig.horizon, default 4)",
    )
    inhand.add_argument(
        "--sample-terminal-cost",
        action="store_true",
        help="reach --sample, trace --policy predictive-sampling: a rollout costs its distance "
        "to the goal at its end, not its mean over the steps (PredictiveSamplingConfig."
        "terminal_cost)",
    )
    inhand.add_argument(
        "--sample-exact-contact",
        action="store_true",
        help="reach --sample, trace --policy predictive-sampling: the planner's model takes "
        "each trial's friction and contact stiffness, not the middle of their ranges "
        "(PredictiveSamplingConfig.exact_contact)",
    )
    inhand.add_argument(
        "--sample-exact-friction",
        action="store_true",
        help="reach --sample, trace --policy predictive-sampling: the planner's model takes "
        "each trial's friction, the contact stiffness the middle of its range "
        "(PredictiveSamplingConfig.exact_friction)",
    )
    inhand.add_argument(
        "--sample-friction-estimate",
        action="store_true",
        help="reach --sample, trace --policy predictive-sampling: the planner's model fits the "
        "trial's friction online, from replays of its own steps with friction values over the "
        "env's range (PredictiveSamplingConfig.friction_estimate)",
    )
    inhand.add_argument(
        "--sample-tactile-estimate",
        action="store_true",
        help="reach --sample, trace --policy predictive-sampling: the planner plans from what a "
        "tactile policy knows, the object at rest at its tactile estimate and the middle of the "
        "env's ranges of mass, gains, friction and stiffness, not the true state "
        "(PredictiveSamplingConfig.tactile_estimate)",
    )
    inhand.add_argument(
        "--sample-middle-physics",
        action="store_true",
        help="reach --sample, trace --policy predictive-sampling: the same on the true pose, the "
        "object at rest with the middle mass, gains, friction and stiffness "
        "(PredictiveSamplingConfig.middle_physics)",
    )
    inhand.add_argument(
        "--sample-elites",
        type=int,
        default=None,
        help="reach --sample, trace --policy predictive-sampling: the planner acts with the mean "
        "of its cheapest K sequences, not the cheapest alone (PredictiveSamplingConfig.elites, "
        "default 1)",
    )
    inhand.add_argument(
        "--sample-no-warm-start",
        action="store_true",
        help="reach --sample, trace --policy predictive-sampling: the planner samples about "
        "holding still every step, not about its last plan (PredictiveSamplingConfig.warm_start "
        "false): its action is a function of the state",
    )
    inhand.add_argument(
        "--sample-knots",
        type=int,
        default=None,
        help="reach --sample, trace --policy predictive-sampling: the planner's noise is drawn at "
        "K knots over the horizon and interpolated linearly, 1 holding it (PredictiveSampling"
        "Config.knots, default 0: every step its own)",
    )
    inhand.add_argument(
        "--sample-gaits",
        type=int,
        default=None,
        help="reach --sample, trace --policy predictive-sampling: G of the noisy sequences lift "
        "one finger (drawn at random) over the first half of the horizon and place it again over "
        "the second (PredictiveSamplingConfig.gaits, default 0)",
    )
    inhand.add_argument(
        "--first-trials",
        type=int,
        default=None,
        help="reach: run only the first N of the --trials drawn (the same grasps, goals and "
        "chunks as the full run's first N rows; pair them with `paired --subset`)",
    )
    inhand.add_argument(
        "--subset",
        action="store_true",
        help="paired: the new CSV may hold only some of the parent's trials (a --first-trials "
        "run); the test is on the trials both hold",
    )
    inhand.add_argument(
        "--sample-noise",
        type=float,
        default=None,
        help="reach --sample, trace --policy predictive-sampling: standard deviation of the "
        "samples about the nominal [action units] (PredictiveSamplingConfig.noise, default 0.3)",
    )
    inhand.add_argument(
        "--sample-position-cost",
        type=float,
        default=None,
        help="reach --sample, trace --policy predictive-sampling: cost per metre of the object's "
        "largest offset from its start [1/m] (PredictiveSamplingConfig.position_cost, "
        "default 20)",
    )
    inhand.add_argument(
        "--sample-offset-limit",
        type=float,
        default=None,
        metavar="M",
        help="reach --sample, trace --policy predictive-sampling: the object's offset from its "
        "start [m] beyond which --sample-offset-limit-cost adds per metre "
        "(PredictiveSamplingConfig.offset_limit, default 0: none)",
    )
    inhand.add_argument(
        "--sample-offset-limit-cost",
        type=float,
        default=None,
        metavar="C",
        help="reach --sample, trace --policy predictive-sampling: cost per metre of the "
        "offset's excess over --sample-offset-limit [1/m] "
        "(PredictiveSamplingConfig.offset_limit_cost, default 200)",
    )
    inhand.add_argument(
        "--sample-offset-at-end",
        action="store_true",
        help="reach --sample, trace --policy predictive-sampling: the position cost and the "
        "offset limit read the object's offset at the rollout's end, not its largest, so a "
        "rollout that brings a slid object back costs less (PredictiveSamplingConfig."
        "offset_at_end)",
    )
    inhand.add_argument(
        "--sample-tracked-particles",
        type=int,
        default=None,
        help="reach --sample, trace --policy predictive-sampling, with --sample-tactile-estimate "
        "and --model-tracking: each sequence is rolled out from this many of the tracker's "
        "particles with their velocities (the heaviest first) and costs its mean over them "
        "(PredictiveSamplingConfig.tracked_particles, default 0: from the estimate, at rest)",
    )
    inhand.add_argument(
        "--sample-particle-cost",
        choices=["mean", "worst"],
        default=None,
        help="reach --sample, trace --policy predictive-sampling, with --sample-tracked-particles "
        "or --sample-friction-starts or --sample-stiffness-starts: a sequence's cost over its "
        "start states, their mean or the "
        "largest (PredictiveSamplingConfig.particle_cost, default mean)",
    )
    inhand.add_argument(
        "--sample-friction-starts",
        type=int,
        default=None,
        help="reach --sample, trace --policy predictive-sampling: each sequence is rolled out "
        "with this many frictions spread over the env's range, its ends included, not the "
        "middle one (PredictiveSamplingConfig.friction_starts, default 0)",
    )
    inhand.add_argument(
        "--sample-stiffness-starts",
        type=int,
        default=None,
        help="reach --sample, trace --policy predictive-sampling: each sequence is rolled out "
        "with this many contact stiffnesses spread log-evenly over the env's range, its ends "
        "included, not the middle one (PredictiveSamplingConfig.stiffness_starts, default 0)",
    )
    inhand.add_argument(
        "--sample-model-time-step",
        type=float,
        default=None,
        help="reach --sample, trace --policy predictive-sampling: the planner's model steps at "
        "this period [s] (a divisor of the policy step, e.g. 0.025), not the env's "
        "(PredictiveSamplingConfig.model_time_step, default 0: the env's)",
    )
    inhand.add_argument(
        "--follow-squeeze-gain",
        type=float,
        default=0.0,
        help="reach --follow, trace --policy reach-following: the follower returns each joint's "
        "squeeze to the grasp's at this rate [1/s] (ReachFollowingConfig.squeeze_gain)",
    )
    inhand.add_argument(
        "--replay",
        action="store_true",
        help="trace: also replay.html, a standalone Meshcat replay of the trials side by side "
        "(each object with triads at its goal orientation, long, and at its estimate, short)",
    )
    inhand.add_argument(
        "--out-agent",
        default=None,
        help="fit-critic, fit-estimator: the refit agent's name (models/agents)",
    )
    inhand.add_argument(
        "--trials-file", default=None, help="fit-critic: refit to these saved trials (.npz)"
    )
    inhand.add_argument(
        "--object", default=None, help="evaluate on this object (eval; default: the agent's)"
    )
    inhand.add_argument(
        "--goal-angles",
        nargs=2,
        type=float,
        metavar=("MIN", "MAX"),
        default=None,
        help="eval, trace, fit-estimator: goals this far [rad] from the grasp's orientation "
        "(default: uniform SO(3))",
    )
    inhand.add_argument(
        "--in-grasp-baseline",
        action="store_true",
        help="eval: also the scripted in-grasp rotation on the true pose (in_grasp_*) and on the "
        "tactile estimate (in_grasp_estimate_*)",
    )
    inhand.add_argument(
        "--in-grasp-squeeze-gain",
        type=float,
        default=0.0,
        help="eval, trace: the scripted rotation returns each joint's squeeze to the grasp's at "
        "this rate [1/s] (InGraspConfig.squeeze_gain)",
    )
    inhand.add_argument(
        "--in-grasp-hold-angle",
        type=float,
        default=0.0,
        help="eval, trace: the scripted rotation holds its targets within this angle [rad] of "
        "the goal (InGraspConfig.hold_angle)",
    )
    inhand.add_argument(
        "--success-at-tau",
        action="store_true",
        help="eval: also judge the same trials by the paper's protocol, within the success "
        "angle after the 10 s (success_at_tau_*); fit-critic, fit-estimator, trace: trials "
        "judged so (each runs its full 10 s unless dropped)",
    )
    inhand.add_argument(
        "--stop-angle",
        type=float,
        default=0.0,
        help="eval, trace, fit-critic, fit-estimator: the agent stops (holds its targets) while "
        "its estimate is within this angle [rad] of the goal (the paper's stop when the estimate "
        "reaches the goal; 0: never)",
    )
    inhand.add_argument("--seed", type=int, default=0)
    inhand.add_argument("--json", default=None, help="write the figures here (eval)")
    inhand.add_argument(
        "--trials-csv",
        default=None,
        help="eval: also every trial's outcomes here, one row per trial and a column group "
        "per policy and protocol run; reach: each trial's reach",
    )
    inhand.add_argument(
        "--config", default="models/agents/cuboid/config.yaml", help="InHandTrainConfig YAML"
    )
    inhand.add_argument("--overrides", default=None, help="YAML text applied after the file")
    inhand.add_argument("--run-dir", default="runs/cuboid", help="checkpoints, logs, curves")
    inhand.add_argument("--out", default="training_runs.png", help="PNG path (compare)")
    _add_parallel_arguments(inhand)  # eval: trial workers; train: --ray rollout actors
    inhand.set_defaults(func=_inhand, inhand_parser=inhand)

    experiment = sub.add_parser("experiment", help="the paper's simulation experiments")
    experiment.add_argument("kind", choices=["strategies", "correlation"])
    experiment.add_argument(
        "--agent",
        default="cuboid_dagger_estimate_refit",
        help="agent under models/agents (default: the cuboid agent that scores best)",
    )
    experiment.add_argument(
        "--objects", default="cuboid", help="comma-separated names or 'all' (strategies)"
    )
    experiment.add_argument("--object", default="cuboid", help="object (correlation)")
    experiment.add_argument(
        "--trials", type=int, default=1000, help="trials per strategy and object"
    )
    experiment.add_argument(
        "--pairs", type=int, default=40, help="(R_o(0), R_g) pairs (correlation)"
    )
    experiment.add_argument("--repeats", type=int, default=10, help="trials per pair (correlation)")
    experiment.add_argument(
        "--goals",
        choices=["uniform", "stratified"],
        default="uniform",
        help="pair goals uniform on SO(3), or at angles spread over [0, pi] (correlation)",
    )
    experiment.add_argument(
        "--success-at-tau",
        action="store_true",
        help="judge each trial within the success angle after the goal's 10 s (the paper's "
        "protocol), not at the first entry",
    )
    experiment.add_argument(
        "--stop-angle",
        type=float,
        default=0.0,
        help="the agent stops (holds its targets) while its estimate is within this angle [rad] "
        "of the goal (the paper's stop when the estimate reaches the goal; 0: never)",
    )
    experiment.add_argument("--seed", type=int, default=0)
    experiment.add_argument("--out", default="out/experiments", help="output folder")
    experiment.add_argument("--json", default=None)
    _add_parallel_arguments(experiment)
    experiment.set_defaults(func=_experiment)

    perception = sub.add_parser("perception", help="vision pose estimation")
    perception.add_argument("action", choices=["eval"])
    perception.add_argument("--objects", default="all", help="comma-separated names or 'all'")
    perception.add_argument("--trials", type=int, default=10, help="trials per object")
    perception.add_argument("--seed", type=int, default=0)
    perception.add_argument("--config", default=None, help="PerceptionEvalConfig YAML")
    perception.add_argument("--out", default="out/perception", help="CSV and PNG folder")
    perception.add_argument("--json", default=None, help="summary JSON")
    perception.set_defaults(func=_perception)

    models = sub.add_parser("models", help="model files")
    models.add_argument("action", choices=["generate"])
    models.set_defaults(func=_models)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        args.func(args)
    except (ValueError, FileNotFoundError) as e:
        print(f"drake-dex: error: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
