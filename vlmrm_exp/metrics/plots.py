"""Plots a researcher would rather look at than read (PNG, written into the run dir)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from vlmrm_exp.envs.cameras import Camera


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_final_offsets(
    offsets: np.ndarray, cameras: list[Camera], path: Path, success_threshold: float, title: str = ""
) -> None:
    """Final gripper-minus-target offsets: a top view and 3D, with each camera's axis drawn
    through the origin (the target), like the study's Figures 8a/8b and 9a."""
    plt = _plt()
    offsets = np.asarray(offsets, float).reshape(-1, 3)
    dist = np.linalg.norm(offsets, axis=1)
    fig = plt.figure(figsize=(11, 5))
    ax = fig.add_subplot(1, 2, 1)
    sc = ax.scatter(offsets[:, 0], offsets[:, 1], c=dist, cmap="viridis", s=14)
    lim = max(0.1, float(np.abs(offsets[:, :2]).max()) * 1.15) if len(offsets) else 0.3
    for cam, color in zip(cameras, ("tab:red", "tab:orange", "tab:purple")):
        f = cam.forward
        ax.plot(
            [-lim * f[0] * 3, lim * f[0] * 3],
            [-lim * f[1] * 3, lim * f[1] * 3],
            "--",
            color=color,
            label=f"{cam.name} camera axis",
        )
    ax.add_patch(
        plt.Circle(
            (0, 0), success_threshold, fill=False, color="k", lw=1, label=f"success ({success_threshold:g})"
        )
    )
    ax.set(
        xlim=(-lim, lim),
        ylim=(-lim, lim),
        xlabel="x offset",
        ylabel="y offset",
        aspect="equal",
        title="Final offsets, top view",
    )
    ax.legend(fontsize=7, loc="upper right")
    fig.colorbar(sc, ax=ax, label="final distance")
    ax3 = fig.add_subplot(1, 2, 2, projection="3d")
    ax3.scatter(offsets[:, 0], offsets[:, 1], offsets[:, 2], c=dist, cmap="viridis", s=10)
    for cam, color in zip(cameras, ("tab:red", "tab:orange", "tab:purple")):
        f = cam.forward * lim * 1.5
        ax3.plot([-f[0], f[0]], [-f[1], f[1]], [-f[2], f[2]], "--", color=color)
    ax3.set(xlabel="x", ylabel="y", zlabel="z", title="Final offsets, 3D")
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_offset_correlations(offsets: np.ndarray, path: Path) -> np.ndarray:
    """Correlation matrix of (x, y, z, distance) of the final offsets (study's Figure 8c)."""
    plt = _plt()
    offsets = np.asarray(offsets, float).reshape(-1, 3)
    data = np.column_stack([offsets, np.linalg.norm(offsets, axis=1)])
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = np.corrcoef(data, rowvar=False) if len(data) > 1 else np.full((4, 4), np.nan)
    labels = ["x", "y", "z", "distance"]
    fig, ax = plt.subplots(figsize=(4.6, 4))
    im = ax.imshow(corr, vmin=-1, vmax=1, cmap="coolwarm")
    ax.set_xticks(range(4), labels)
    ax.set_yticks(range(4), labels)
    for i in range(4):
        for j in range(4):
            ax.text(
                j,
                i,
                "nan" if np.isnan(corr[i, j]) else f"{corr[i, j]:.2f}",
                ha="center",
                va="center",
                fontsize=8,
            )
    fig.colorbar(im, ax=ax)
    ax.set_title("Final offset correlations")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return corr


def plot_training_curve(curve: list[dict], path: Path) -> None:
    plt = _plt()
    if not curve:
        return
    t = [c["timesteps"] for c in curve]
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.6))
    axes[0].plot(t, [c["gt_success_rate"] for c in curve])
    axes[0].set(xlabel="timesteps", ylabel="ground-truth success (last 100 episodes)", ylim=(-0.02, 1.02))
    axes[1].plot(t, [c["rm_episode_return"] for c in curve], label="reward model", color="tab:blue")
    axes[1].set(xlabel="timesteps", ylabel="reward-model episode return")
    twin = axes[1].twinx()
    twin.plot(t, [c["gt_episode_return"] for c in curve], label="ground truth", color="tab:green")
    twin.set_ylabel("ground-truth episode return")
    fig.legend(loc="lower right", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
