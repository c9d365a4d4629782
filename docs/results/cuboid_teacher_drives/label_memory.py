"""How much of a driving teacher's label its previous label (same copy) predicts, on the
labels a training run kept (its checkpoint's imitation replay: every label with
`imitation_replay_rollouts` large enough).

    python docs/results/cuboid_teacher_drives/label_memory.py runs/drive_ws/checkpoint.pt 4

The second argument is the number of labelled copies over all workers (workers x
teacher_copies): the replay keeps a rollout's labelled rows in step-major order, so they
reshape to (steps, copies, 12). Prints the label variance (summed over the 12 joints), the
residual of the least-squares prediction of a_t from a_{t-1} and R^2. (The few pairs that
straddle an episode's reset are kept.)
"""

import sys

import numpy as np
import torch


def lag_one(sequences: list[np.ndarray]) -> dict[str, float]:
    """The least-squares fit of a_t on a_{t-1} (same copy) over `sequences`, each (T, N, 12):
    the pairs' count, the variance of a_t and the fit's residual (both summed over the
    joints), and R^2. (Also `plan_memory.py`'s fit.)"""
    previous = np.concatenate([s[:-1].reshape(-1, 12) for s in sequences])
    following = np.concatenate([s[1:].reshape(-1, 12) for s in sequences])
    X = np.hstack([previous, np.ones((len(previous), 1))])
    W, *_ = np.linalg.lstsq(X, following, rcond=None)
    residual = float(np.square(following - X @ W).sum(axis=1).mean())
    variance = float(following.var(axis=0).sum())
    return {
        "pairs": len(following),
        "variance": variance,
        "residual": residual,
        "r2": 1.0 - residual / variance,
    }


def main(checkpoint: str, copies: int) -> None:
    progress = torch.load(checkpoint, weights_only=False)["progress"]
    replay = (
        progress["imitation_replay"] if isinstance(progress, dict) else progress.imitation_replay
    )
    fit = lag_one([labels.numpy().reshape(-1, copies, 12) for _, labels in replay["rollouts"]])
    print(
        f"label pairs {fit['pairs']}  variance {fit['variance']:.3f}  residual given the "
        f"previous label {fit['residual']:.3f}  R^2 {fit['r2']:.3f}"
    )


if __name__ == "__main__":
    main(sys.argv[1], int(sys.argv[2]))
