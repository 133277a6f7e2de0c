"""The study's figures and tables drawn from multirun dirs, one task each.

- ``task=landscape_figure`` (Figure 2): every job's reward-vs-variable curve of one or more
  landscape sweeps (experiment=prompt_search / alpha_search with task=landscape) in one panel
  per sweep dir, labelled by what tells the jobs apart (goal, baseline, alpha, rm), with the peak
  ratios. ``landscape_figure.png`` + ``.json``.
- ``task=training_curves`` (Figure 5): the training curves of several runs overlaid, grouped like
  task=report (overrides other than the seed): ground-truth success, ground-truth return and the
  reward model's return against steps, mean and spread (std) over the seeds.
  ``training_curves.png`` + ``.json``.
- ``task=success_table`` (Section 5.1.1): success per env x reward model, zero-shot vs few-shot,
  mean ± std over seeds, beside the study's numbers (experiment=env_rm makes the runs).
  ``success_table.md`` + ``.csv`` + ``.json``.

A dir without the files a task needs is one ConfigError line naming the file and the command
that makes it.
"""

from __future__ import annotations

import json
import warnings
from pathlib import Path

import numpy as np
import yaml
from omegaconf import DictConfig, OmegaConf

from vlmrm_exp.errors import ConfigError

CURVE_METRICS = (
    ("gt_success_rate", "ground-truth success"),
    ("gt_episode_return", "ground-truth episode return"),
    ("rm_episode_return", "reward-model episode return"),
)
# The study's Section 5.1.1 numbers (success rates; words where it gives none): (env, rm, shots).
# The study's own words per (env, rm, few-shot), with the section (Section 5.1.1 unless said).
STUDY_SUCCESS = {
    ("cartpole", "qwen25vl", "few-shot"): "task success faster than the baseline (5.1.1, Figure 5)",
    (
        "cartpole",
        "qwen25vl",
        "zero-shot",
    ): 'solved; few-shot "vastly improved the rewards reliability" (Figure 5)',
    ("cartpole", "clip", "zero-shot"): 'completed, "approximately 3 times more training steps" (5.1.1)',
    ("minigrid", "ground_truth", "zero-shot"): '"easily solved using PPO" (5.1.1)',
    ("minigrid", "clip", "zero-shot"): '"failed completely" (5.1.1)',
    ("minigrid", "gemma3", "few-shot"): "1.00 (5.1.1)",
    ("taxi", "ground_truth", "zero-shot"): "1.00 (5.1.1)",
    # the paper does not say whether Taxi's Gemma-3 run had examples: shown beside both
    ("taxi", "gemma3", "few-shot"): "0.93 (5.1.1; with or without examples not stated)",
    ("taxi", "gemma3", "zero-shot"): "0.93 (5.1.1; with or without examples not stated)",
    ("taxi", "clip", "zero-shot"): "0.00 (5.1.1)",
    ("fetch_reach", "gemma3", "few-shot"): "0.07 one camera, 0.41 split (5.3.4)",
}


def multirun_dirs(cfg: DictConfig) -> list[Path]:
    spec = cfg.task.get("multirun_dir")
    if not spec:
        raise ConfigError(
            f"task.multirun_dir is not set: task={cfg.task.name} task.multirun_dir=outputs/multirun/<date>/<time>"
        )
    dirs = [Path(d) for d in (OmegaConf.to_container(spec) if OmegaConf.is_list(spec) else [spec])]
    for d in dirs:
        if not d.is_dir():
            raise ConfigError(f"task.multirun_dir={d}: no such directory")
    return dirs


def jobs_with(dirs: list[Path], filename: str, made_by: str) -> list[tuple[Path, dict]]:
    """(job dir, {override key: value}) of every job dir holding ``filename``, in order."""
    out = []
    for d in dirs:
        for job in sorted(p for p in d.iterdir() if p.is_dir()):
            if (job / filename).is_file():
                overrides = {}
                path = job / ".hydra" / "overrides.yaml"
                for item in (yaml.safe_load(path.read_text()) or []) if path.is_file() else []:
                    key, _, value = item.lstrip("+~").partition("=")
                    overrides[key] = value
                out.append((job, overrides))
    if not out:
        raise ConfigError(
            f"task.multirun_dir={','.join(map(str, dirs))}: no job dir there has a {filename} "
            f"(made by {made_by})"
        )
    return out


def job_config(job: Path) -> dict:
    """The job's resolved config (its config.yaml), else Hydra's copy of it."""
    for path in (job / "config.yaml", job / ".hydra" / "config.yaml"):
        if path.is_file():
            return yaml.safe_load(path.read_text()) or {}
    return {}


def _varying(dicts: list[dict], keys) -> list[str]:
    return [k for k in keys if len({json.dumps(d.get(k), default=str) for d in dicts}) > 1]


# ---- Figure 2

LANDSCAPE_FIELDS = ("rm", "goal", "baseline", "alpha")


def landscape_figure(cfg: DictConfig, run_dir: Path) -> dict:
    if cfg.task.normalize not in ("minmax", "none"):
        raise ConfigError(f"task.normalize={cfg.task.normalize!r}: allowed values are minmax, none")
    panels = [_landscape_panel(d, cfg.task.normalize) for d in multirun_dirs(cfg)]
    _plot_landscapes(
        panels, cfg.task.normalize, cfg.task.get("title_note") or "", run_dir / "landscape_figure.png"
    )
    result = {"panels": panels, "normalize": cfg.task.normalize}
    (run_dir / "landscape_figure.json").write_text(json.dumps(result, indent=1))
    if cfg.verbose:
        print(
            f"  {sum(len(p['curves']) for p in panels)} curves in {len(panels)} panel(s): landscape_figure.png\n"
            f"  run dir: {run_dir}"
        )
    return result


def _landscape_panel(d: Path, normalize: str) -> dict:
    """One sweep dir's curves, each labelled by the fields that differ between its jobs."""
    results = [
        json.loads((job / "landscape.json").read_text())
        for job, _ in jobs_with(
            [d],
            "landscape.json",
            "python -m vlmrm_exp -m experiment=prompt_search task=landscape env=cartpole rm=clip",
        )
    ]
    varying = _varying(results, LANDSCAPE_FIELDS) or ["rm"]
    curves = []
    for r in results:
        rewards = np.asarray(r["rewards"], float)
        span = rewards.max() - rewards.min()
        shown = (rewards - rewards.min()) / span if normalize == "minmax" and span > 0 else rewards
        curves.append(
            {
                "label": ", ".join(f"{k}={r.get(k)}" for k in varying),
                "variable": r["variable"],
                "target": r["target"],
                "values": r["values"],
                "rewards": r["rewards"],
                "shown": shown.tolist(),
                "peak_ratio": r.get("peak_ratio"),
                "peak_ratio_shifted": r.get("peak_ratio_shifted"),
                "target_rank": r.get("target_rank"),
            }
        )
    return {"multirun_dir": str(d), "varying": varying, "curves": curves}


def _plot_landscapes(panels: list[dict], normalize: str, title_note: str, path: Path) -> None:
    from vlmrm_exp.metrics.plots import _plt

    plt = _plt()
    most = max(len(p["curves"]) for p in panels)  # the legends go below the panels
    fig, axes = plt.subplots(1, len(panels), figsize=(7.5 * len(panels), 4.5 + 0.16 * most), squeeze=False)
    for ax, panel in zip(axes[0], panels):
        for c in panel["curves"]:
            ratio = c["peak_ratio"] if c["peak_ratio"] is not None else c["peak_ratio_shifted"]
            ax.plot(c["values"], c["shown"], label=f"{c['label']} (peak {_fmt(ratio)})", lw=1.2)
        first = panel["curves"][0]
        ax.axvline(first["target"], color="red", ls="--", lw=1)
        ax.set(
            xlabel=first["variable"],
            ylabel="reward" + (" (min-max per curve)" if normalize == "minmax" else ""),
            title=f"varying {', '.join(panel['varying'])}",
        )
        ax.legend(fontsize=6, loc="upper center", bbox_to_anchor=(0.5, -0.13))
    fig.suptitle(f"Reward landscapes (the study's Figure 2){title_note}", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _fmt(v) -> str:
    return "n/a" if v is None else f"{v:.2f}"


# ---- Figure 5


def curve_stats(
    curves: list[list[dict]], metric: str
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(timesteps, mean, std, n) of ``metric`` over runs: each run's curve linearly interpolated
    onto the union of all runs' timesteps, inside its own range only (no extrapolation)."""
    steps = np.unique(np.concatenate([[p["timesteps"] for p in c] for c in curves]))
    table = np.full((len(curves), len(steps)), np.nan)
    for i, c in enumerate(curves):
        t = np.array([p["timesteps"] for p in c], float)
        v = np.array([p[metric] for p in c], float)
        inside = (steps >= t.min()) & (steps <= t.max())
        table[i, inside] = np.interp(steps[inside], t, v)
    n = np.sum(~np.isnan(table), axis=0)
    with warnings.catch_warnings():  # a step no run reaches is NaN, not a warning
        warnings.simplefilter("ignore", RuntimeWarning)
        return steps, np.nanmean(table, axis=0), np.nanstd(table, axis=0), n


def training_curves(cfg: DictConfig, run_dir: Path) -> dict:
    from vlmrm_exp.analysis.report import group_keys
    from vlmrm_exp.metrics.plots import _plt

    jobs = jobs_with(
        multirun_dirs(cfg),
        "training_curve.json",
        "a training multirun: python -m vlmrm_exp -m env=cartpole rm=ground_truth,clip seed=0,1,2",
    )
    rows = [{**o, "job": j} for j, o in jobs]
    keys = group_keys(rows, list(dict.fromkeys(k for _, o in jobs for k in o)), cfg.task.seed_key)
    groups: dict[tuple, list] = {}
    for job, overrides in jobs:
        curve = json.loads((job / "training_curve.json").read_text())
        if curve:
            groups.setdefault(tuple(overrides.get(k, "") for k in keys), []).append(curve)
    if not groups:
        raise ConfigError(
            "task=training_curves: every training_curve.json is empty (runs shorter than "
            "task.curve_every, or no episode finished)"
        )
    out = []
    for key, curves in groups.items():
        g = {
            "label": ", ".join(f"{k}={v}" for k, v in zip(keys, key) if v != "") or "all",
            **dict(zip(keys, key)),
            "n_runs": len(curves),
        }
        for metric, _ in CURVE_METRICS:
            steps, mean, std, n = curve_stats(curves, metric)
            g["timesteps"] = steps.tolist()
            g[f"{metric}_mean"], g[f"{metric}_std"], g["n"] = mean.tolist(), std.tolist(), n.tolist()
        out.append(g)
    plt = _plt()
    fig, axes = plt.subplots(1, len(CURVE_METRICS), figsize=(5.2 * len(CURVE_METRICS), 4))
    for ax, (metric, title) in zip(axes, CURVE_METRICS):
        for g in out:
            t, m, s = (np.array(g[k], float) for k in ("timesteps", f"{metric}_mean", f"{metric}_std"))
            (line,) = ax.plot(t, m, label=f"{g['label']} (n={g['n_runs']})")
            ax.fill_between(t, m - s, m + s, color=line.get_color(), alpha=0.2)
        ax.set(xlabel="timesteps", title=title)
    axes[0].set_ylim(-0.02, 1.02)
    axes[0].legend(fontsize=7)
    fig.suptitle("Training curves, mean ± std over seeds (the study's Figure 5)", fontsize=10)
    fig.tight_layout()
    fig.savefig(run_dir / "training_curves.png", dpi=110)
    plt.close(fig)
    result = {"group_keys": keys, "groups": out}
    (run_dir / "training_curves.json").write_text(json.dumps(result, indent=1))
    if cfg.verbose:
        print(f"  {len(out)} group(s), {len(jobs)} runs: training_curves.png\n  run dir: {run_dir}")
    return result


# ---- Section 5.1.1


def _shots(job: Path, conf: dict) -> str:
    """few-shot only where the model was shown examples: a model that takes none (CLIP, ground
    truth) is zero-shot whatever few_shot config was composed beside it."""
    from vlmrm_exp.rewards import model_capabilities

    if (conf.get("few_shot") or {}).get("name", "none") == "none":
        return "zero-shot"
    try:
        caps = model_capabilities(OmegaConf.create(conf["rm"]))
    except Exception as e:  # noqa: BLE001 - any failure means the label cannot be known
        raise ConfigError(f"{job}: cannot tell whether its reward model was shown examples ({e})") from None
    return "few-shot" if caps.examples else "zero-shot"


def steps_to_success(job: Path, level: float) -> int | None:
    """The first training step from which the job's rolling training success stays at ``level`` or
    above to the end (None: never, or no curve). Held, not first reached: the first points average
    a handful of episodes, and a lucky early one says nothing."""
    path = job / "training_curve.json"
    curve = json.loads(path.read_text()) if path.is_file() else []
    held = None
    for point in curve:
        if point.get("gt_success_rate", 0.0) >= level:
            held = int(point["timesteps"]) if held is None else held
        else:
            held = None
    return held


def success_table(cfg: DictConfig, run_dir: Path) -> dict:
    from vlmrm_exp.analysis.multirun import write_tables

    jobs = jobs_with(multirun_dirs(cfg), "metrics.json", "python -m vlmrm_exp -m experiment=env_rm")
    # One result per seed in each cell: a model shown no examples runs the same experiment under
    # few_shot=none and few_shot=<env>, so the few_shot=none run stands for that seed.
    confs = {job: job_config(job) for job, _ in jobs}
    cells: dict[tuple, dict] = {}
    for job in sorted(confs, key=lambda j: (confs[j].get("few_shot") or {}).get("name", "none") != "none"):
        conf = confs[job]
        key = (
            (conf.get("env") or {}).get("name", "?"),
            (conf.get("rm") or {}).get("name", "?"),
            _shots(job, conf),
        )
        success = json.loads((job / "metrics.json").read_text()).get("success_rate")
        reached = steps_to_success(job, float(cfg.task.get("success_level", 0.8)))
        cells.setdefault(key, {}).setdefault(conf.get("seed"), (success, reached))
    rows = []
    for (env, rm, shots), by_seed in cells.items():
        vals = np.array([s for s, _ in by_seed.values() if s is not None], float)
        steps = [r for _, r in by_seed.values() if r is not None]
        rows.append(
            {
                "env": env,
                "rm": rm,
                "few_shot": shots,
                "n": len(vals),
                "success_rate": float(vals.mean()) if len(vals) else None,
                "success_rate_std": float(vals.std()) if len(vals) else None,
                "success": "n/a" if not len(vals) else f"{vals.mean():.2f} ± {vals.std():.2f}",
                "steps_to_success": steps,
                "steps to success": (
                    f"{np.mean(steps):.0f} ({len(steps)}/{len(by_seed)} seeds)"
                    if steps
                    else f"never (0/{len(by_seed)})"
                ),
                "study": STUDY_SUCCESS.get((env, rm, shots), ""),
            }
        )
    rows.sort(key=lambda r: (r["env"], r["rm"], r["few_shot"] != "zero-shot"))
    md = write_tables(
        rows,
        run_dir / "success_table",
        ["env", "rm", "few_shot", "n", "success", "steps to success", "study"],
    )
    (run_dir / "success_table.json").write_text(json.dumps({"rows": rows}, indent=1))
    if cfg.verbose:
        print(md + f"  run dir: {run_dir}")
    return {"rows": rows}
