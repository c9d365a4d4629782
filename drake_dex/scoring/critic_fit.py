"""Refitting an agent's critic to the one-goal trials that scoring asks about
(`drake-dex inhand fit-critic`).

A training run's critic values its training distribution: goals within the curriculum's
angle (at most 0.95 rad for the cuboid agents), up to five goals an episode, the stochastic
policy, the estimator coupled to the true pose. Scoring asks about something else: v_s at
t = 0, on the scorer's input (the planned grasp, zero velocity and uncertainty), for one goal
anywhere on SO(3), with the deterministic policy that is then executed.

This module runs that policy on such trials (the evaluation's trials: domain randomisation,
a noisy initial vision estimate, rho = 0), records each trial's discounted returns from its
start, and fits both critic heads to them on the scorer's inputs: Monte Carlo policy
evaluation at t = 0. The trials are half goals uniform on SO(3) (what the strategies score)
and half goals at an angle uniform in [0, pi] from the grasp's orientation (many more near
goals, so the fit sees successes). The actor and the estimator are copied unchanged: the
refit agent acts exactly as the original; only its scores differ.

With `success_at_timeout` (`--success-at-tau`), the trials are judged by the paper's
protocol, within the success angle after the goal's 10 s, so v_s(0) is fitted to the
discounted success at tau: what the at-tau experiments ask. With `stop_angle`
(`--stop-angle`), the policy run is the agent that stops while its estimate is that near the
goal (`StopAtGoal`), so the critic values what is then executed.
"""

import shutil
from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import torch  # noqa: E402
from scipy.stats import mannwhitneyu  # noqa: E402

from drake_dex.geometry import rotations_at_angles, uniform_rotations  # noqa: E402
from drake_dex.io import atomic_write, write_json, write_png, write_rows_csv  # noqa: E402
from drake_dex.learning.agent import InHandAgent  # noqa: E402
from drake_dex.learning.checkpoints import save_agent_export  # noqa: E402
from drake_dex.learning.evaluation import (  # noqa: E402
    DEFAULT_TRIAL_OPTIONS,
    TrialRunOptions,
    run_trials_parallel,
)
from drake_dex.learning.inhand_env import SHAPES  # noqa: E402
from drake_dex.learning.networks import TwoHeadCritic  # noqa: E402
from drake_dex.objects import get_object  # noqa: E402
from drake_dex.observation import ShapeEncoder  # noqa: E402
from drake_dex.planning.grasp import Grasp, load_grasps  # noqa: E402
from drake_dex.scoring.critic_scoring import trial_critic_inputs  # noqa: E402
from drake_dex.scoring.experiments import pearson_with_ci, protocol_name  # noqa: E402

PROTOCOL = ("success_at_timeout", "stop_angle")
"""`CriticFitData`'s fields that say how the trials were run (files before them lack them)."""
TRIALS_FILE = "critic_fit_trials.npz"
"""The simulated trials a refit agent was fitted to (refit again with `--trials-file`)."""


@dataclass
class CriticFitData:
    """One-goal trials and their outcomes: trial k started from grasp `grasp_index[k]` with
    goal `R_HG[k]` and earned the discounted returns `return_dense[k]`, `return_sparse[k]`."""

    grasp_index: np.ndarray  # (n,) int
    R_HG: np.ndarray  # (n, 3, 3)
    return_dense: np.ndarray  # (n,)
    return_sparse: np.ndarray  # (n,)
    success: np.ndarray  # (n,) bool
    drop: np.ndarray  # (n,) bool
    success_at_timeout: bool = False  # judged after the 10 s (the paper's protocol)
    stop_angle: float = 0.0  # [rad] the agent stopped this near the goal (0: never)

    def save(self, path: Path) -> Path:
        arrays = {name: getattr(self, name) for name in self.__dataclass_fields__}
        return atomic_write(path, lambda f: np.savez_compressed(f, **arrays), binary=True)

    @classmethod
    def load(cls, path: Path) -> "CriticFitData":
        """The saved trials; files saved before the protocol was stored were judged at the
        first entry, with an agent that never stopped."""
        with np.load(path) as data:
            protocol = {name: cls.__dataclass_fields__[name].default for name in PROTOCOL}
            required = set(cls.__dataclass_fields__) - set(protocol)
            missing = required - set(data.files)
            if missing:
                raise ValueError(f"{path} lacks the arrays {sorted(missing)}")
            for name, default in protocol.items():
                if name in data.files:
                    protocol[name] = type(default)(data[name])
            return cls(**{name: data[name] for name in required}, **protocol)

    def check_protocol(self, source: Path, success_at_timeout: bool, stop_angle: float) -> None:
        """A clear error if these trials were run another way than the fit asks."""
        wanted = {"success_at_timeout": success_at_timeout, "stop_angle": stop_angle}
        differences = [
            f"{name}={getattr(self, name)} (asked: {value})"
            for name, value in wanted.items()
            if getattr(self, name) != value
        ]
        if differences:
            raise ValueError(f"{source} was run with {', '.join(differences)}")


@dataclass(frozen=True)
class CriticFitOptions:
    """The regression: Adam on both heads, each head's squared error divided by the variance
    of its targets (so the dense return's scale does not drown the sparse head), early
    stopping on the held-out trials' sparse error."""

    validation_fraction: float = 0.2
    epochs: int = 300
    batch_size: int = 256
    learning_rate: float = 1e-4
    weight_decay: float = 1e-5
    patience: int = 30  # epochs without a better validation error before stopping

    def __post_init__(self) -> None:
        if not 0.0 < self.validation_fraction < 1.0:
            raise ValueError(f"validation_fraction={self.validation_fraction} must be in (0, 1)")
        for name in ("epochs", "batch_size", "patience"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name}={getattr(self, name)} must be at least 1")
        if self.learning_rate <= 0 or self.weight_decay < 0:
            raise ValueError(
                f"learning_rate={self.learning_rate} must be positive and "
                f"weight_decay={self.weight_decay} non-negative"
            )


def draw_fit_trials(
    grasps: list[Grasp], trials: int, rng: np.random.Generator
) -> list[tuple[int, np.ndarray]]:
    """2 x `trials` (grasp index, R_HG): a random grasp each; goals uniform on SO(3) for the
    first half, at an angle uniform in [0, pi] from the grasp's orientation for the second."""
    if trials < 1:
        raise ValueError(f"trials must be at least 1; got {trials}")
    chosen = rng.integers(len(grasps), size=2 * trials)
    R_HO = np.stack([grasps[g].X_HO.rotation().matrix() for g in chosen[trials:]])
    goals = np.concatenate(
        [
            uniform_rotations(rng, trials),
            rotations_at_angles(rng, R_HO, rng.uniform(0.0, np.pi, trials)),
        ]
    )
    return [(int(g), R) for g, R in zip(chosen, goals, strict=True)]


def _check_single_object(agent: InHandAgent) -> None:
    if agent.object_name == SHAPES:
        raise ValueError(f"fit-critic fits an agent trained for one object; {agent.name} is not")


def collect_fit_data(
    agent: InHandAgent,
    trials: int,
    seed: int,
    options: TrialRunOptions = DEFAULT_TRIAL_OPTIONS,
    success_at_timeout: bool = False,
    stop_angle: float = 0.0,
) -> CriticFitData:
    """Runs the agent's deterministic policy on `draw_fit_trials` (2 x `trials` trials);
    `success_at_timeout`: judged after each goal's 10 s (the paper's protocol); `stop_angle`:
    the agent stops while its estimate is this near the goal (0: never)."""
    _check_single_object(agent)
    grasps = load_grasps(agent.grasp_file(agent.object_name), stable_only=True)
    scripted = draw_fit_trials(grasps, trials, np.random.default_rng(seed))
    outcomes = run_trials_parallel(
        agent,
        agent.object_name,
        scripted,
        seed,
        options,
        success_at_timeout=success_at_timeout,
        stop_angle=stop_angle,
    )
    return CriticFitData(
        grasp_index=np.array([g for g, _ in scripted]),
        R_HG=np.stack([R for _, R in scripted]),
        return_dense=outcomes["return_dense"],
        return_sparse=outcomes["return_sparse"],
        success=outcomes["success"],
        drop=outcomes["drop"],
        success_at_timeout=success_at_timeout,
        stop_angle=stop_angle,
    )


def _auc(scores: np.ndarray, positive: np.ndarray) -> float:
    """Area under the ROC curve of `scores` for `positive` (Mann-Whitney U / (n1 n0))."""
    if positive.all() or not positive.any():
        return float("nan")
    u = mannwhitneyu(scores[positive], scores[~positive]).statistic
    return float(u / (positive.sum() * (~positive).sum()))


@torch.no_grad()
def critic_fit_metrics(
    critic: TwoHeadCritic, inputs: torch.Tensor, data: CriticFitData, index: np.ndarray
) -> dict[str, float]:
    """How well the heads predict the trials `index`: squared errors, and for v_s the AUC of
    success and the Pearson r with the sparse return."""
    v_dense, v_sparse = (v.numpy() for v in critic(inputs[index]))
    sparse, dense = data.return_sparse[index], data.return_dense[index]
    return {
        "v_sparse_mse": float(np.mean((v_sparse - sparse) ** 2)),
        "v_sparse_auc": _auc(v_sparse, data.success[index].astype(bool)),
        "v_sparse_pearson_r": pearson_with_ci(v_sparse, sparse)[0],
        "v_dense_mse": float(np.mean((v_dense - dense) ** 2)),
    }


def split_trials(n: int, validation_fraction: float, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """(held-out, training) trial indices: a seeded random split."""
    held_out = int(round(validation_fraction * n))
    if not 1 <= held_out < n:
        raise ValueError(f"{n} trials cannot be split with {validation_fraction} held out")
    order = np.random.default_rng(seed).permutation(n)
    return order[:held_out], order[held_out:]


def fit_critic(
    critic: TwoHeadCritic,
    inputs: np.ndarray,
    data: CriticFitData,
    seed: int,
    options: CriticFitOptions = CriticFitOptions(),
) -> tuple[TwoHeadCritic, list[dict[str, float]], dict]:
    """Fits a copy of `critic` (normaliser held) to the trials' returns.

    Returns:
        The fitted critic (the epoch with the lowest held-out sparse error), one row of
        losses per epoch, and the held-out metrics before and after.
    """
    n = len(data.return_sparse)
    if inputs.shape[0] != n:
        raise ValueError(f"{inputs.shape[0]} inputs for {n} trials")
    validation, training = split_trials(n, options.validation_fraction, seed)
    generator = torch.Generator().manual_seed(seed)
    x = torch.as_tensor(inputs, dtype=torch.float32)
    y_dense = torch.as_tensor(data.return_dense, dtype=torch.float32)
    y_sparse = torch.as_tensor(data.return_sparse, dtype=torch.float32)
    scale_dense = max(float(y_dense[training].var()), 1e-8)
    scale_sparse = max(float(y_sparse[training].var()), 1e-8)
    fitted = TwoHeadCritic(**critic.spec)
    fitted.load_state_dict(critic.state_dict())
    before = critic_fit_metrics(critic, x, data, validation)
    optimizer = torch.optim.Adam(
        fitted.value_net.parameters(), lr=options.learning_rate, weight_decay=options.weight_decay
    )
    best_error, best_state, stale, history = before["v_sparse_mse"], None, 0, []
    for epoch in range(options.epochs):
        permutation = torch.as_tensor(training)[torch.randperm(len(training), generator=generator)]
        losses = []
        for start in range(0, len(permutation), options.batch_size):
            batch = permutation[start : start + options.batch_size]
            v_dense, v_sparse = fitted(x[batch])
            loss = ((v_sparse - y_sparse[batch]) ** 2).mean() / scale_sparse + (
                (v_dense - y_dense[batch]) ** 2
            ).mean() / scale_dense
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
            losses.append(loss.item())
        metrics = critic_fit_metrics(fitted, x, data, validation)
        history.append({"epoch": epoch, "train_loss": float(np.mean(losses)), **metrics})
        if metrics["v_sparse_mse"] < best_error:
            best_error, stale = metrics["v_sparse_mse"], 0
            best_state = {k: v.clone() for k, v in fitted.state_dict().items()}
        else:
            stale += 1
            if stale >= options.patience:
                break
    # The best epoch, or the original critic if no epoch beat it on the held-out trials.
    fitted.load_state_dict(best_state if best_state is not None else critic.state_dict())
    fitted.eval()
    after = critic_fit_metrics(fitted, x, data, validation)
    summary = {
        "trials": n,
        "validation_trials": len(validation),
        "epochs_run": len(history),
        "before": before,
        "after": after,
        "improved": best_state is not None,
    }
    return fitted, history, summary


def _plot_calibration(
    path: Path, values: dict[str, np.ndarray], returns: np.ndarray, bins: int = 10
) -> Path:
    """Held-out mean sparse return against binned v_s (deciles of each critic's values)."""
    fig, ax = plt.subplots(figsize=(5.5, 4.5))
    top = max(float(returns.max()), *(float(v.max()) for v in values.values()), 0.05)
    ax.plot([0, top], [0, top], "k--", lw=0.8, label="calibrated")
    for label, v in values.items():
        edges = np.unique(np.quantile(v, np.linspace(0, 1, bins + 1)))
        which = np.clip(np.searchsorted(edges, v, side="right") - 1, 0, len(edges) - 2)
        centers = [v[which == b].mean() for b in range(len(edges) - 1) if (which == b).any()]
        means = [returns[which == b].mean() for b in range(len(edges) - 1) if (which == b).any()]
        ax.plot(centers, means, "o-", label=label)
    ax.set_xlabel("v_s(0) predicted (decile means)")
    ax.set_ylabel("discounted success observed")
    ax.set_title("critic calibration on held-out trials", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return write_png(path, fig)


def refit_agent(
    agent_name: str,
    out_dir: Path,
    trials: int,
    seed: int,
    run_options: TrialRunOptions = DEFAULT_TRIAL_OPTIONS,
    fit_options: CriticFitOptions = CriticFitOptions(),
    trials_file: Path | None = None,
    success_at_timeout: bool = False,
    stop_angle: float = 0.0,
) -> dict:
    """Writes `out_dir`: the agent (`agent.pt`, `estimator.pt`, `config.yaml`) with its
    critic refit to one-goal trials (see the module docstring), the trials
    (`critic_fit_trials.npz`), the losses per epoch (`critic_fit.csv`), a calibration plot
    (`critic_fit.png`) and the held-out metrics (`critic_fit.json`).

    `trials_file`: fit to these saved trials instead of simulating new ones (run as
    `success_at_timeout` and `stop_angle` say: a file run another way is an error).
    """
    agent = InHandAgent.load(agent_name)
    _check_single_object(agent)
    out_dir = Path(out_dir)
    if out_dir.resolve() == agent.folder:
        raise ValueError(f"out_dir {out_dir} is the agent's own folder; name a new agent")
    if trials_file is not None:
        data = CriticFitData.load(Path(trials_file))
        data.check_protocol(Path(trials_file), success_at_timeout, stop_angle)
    else:
        data = collect_fit_data(agent, trials, seed, run_options, success_at_timeout, stop_angle)
    grasps = load_grasps(agent.grasp_file(agent.object_name), stable_only=True)
    if data.grasp_index.max(initial=0) >= len(grasps):
        raise ValueError(
            f"the trials use grasp {data.grasp_index.max()}; {agent.name} has {len(grasps)}"
        )
    encoder = ShapeEncoder(get_object(agent.object_name))
    inputs = trial_critic_inputs(grasps, data.grasp_index, data.R_HG, encoder)
    critic, history, summary = fit_critic(agent.critic, inputs, data, seed, fit_options)

    out_dir.mkdir(parents=True, exist_ok=True)
    # What loading needs; the training log and curve stay with the agent that was trained.
    for name in ("estimator.pt", "config.yaml"):
        shutil.copyfile(agent.folder / name, out_dir / name)
    save_agent_export(
        out_dir / "agent.pt", actor=agent.actor, critic=critic, config=agent.config.ppo
    )
    data.save(out_dir / TRIALS_FILE)
    write_rows_csv(out_dir / "critic_fit.csv", history, None if history else ["epoch"])
    validation, _ = split_trials(len(inputs), fit_options.validation_fraction, seed)
    x = torch.as_tensor(inputs[validation])
    with torch.no_grad():
        values = {
            f"{agent.name} (trained)": agent.critic(x)[1].numpy(),
            "refit": critic(x)[1].numpy(),
        }
    _plot_calibration(out_dir / "critic_fit.png", values, data.return_sparse[validation])
    summary.update(
        agent=agent.name,
        refit_agent=out_dir.name,
        seed=seed,
        protocol=protocol_name(success_at_timeout),
        stop_angle=stop_angle,
        success_rate=float(data.success.mean()),
        drop_rate=float(data.drop.mean()),
        trials_file=str(trials_file) if trials_file else TRIALS_FILE,
    )
    write_json(out_dir / "critic_fit.json", summary)
    return summary
