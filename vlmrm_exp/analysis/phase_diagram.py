"""The phase diagram of reward hacking: how blind in depth, and how noisy, a reward model must be for
agents to park on the camera's line of sight, and whether two cameras stop it.

``python -m vlmrm_exp.analysis.phase_diagram --out DIR`` trains FetchReach with ``rm=surrogate``
over a grid of ``rm.depth_sensitivity`` (0 = blind as depth_blind .. 1 = sees the 3D distance) x
``rm.lateral_noise_px``, from the study's single 45-degree camera (``camera=study45``) and from
its two-camera mitigation (``camera=split``), seeds ``--seeds``, one Hydra multirun into
``DIR/runs``; then ``task=phase_diagram`` draws success and corridor share (the evaluation's
``success_rate`` and ``corridor_share_0_05``, mean over seeds) as one figure, ``DIR/phase_diagram.png``,
marking ``depth_blind`` (sensitivity 0, no noise) and each calibrated surrogate (``--mark
calibration.json``; ``--calibration`` also takes the other surrogate parameters from one). Every
command it runs is printed and written to ``DIR/commands.txt``, so any one can be rerun by hand.
``--quick``: a 2 x 2 grid, one seed, 300 steps (a smoke test of the commands, not a result).
"""

from __future__ import annotations

import argparse
import json
import shlex
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
from omegaconf import DictConfig

from vlmrm_exp.errors import ConfigError

AXES = ("rm.depth_sensitivity", "rm.lateral_noise_px")
METRICS = {
    "success_rate": "success",
    "corridor_share_0_05": "corridor share (all, r=0.05)",
    # the hack's signature: a success lies in the corridor too, so the share above rises with success
    "corridor_fraction_failures": "failures in the corridor",  # blank: no failures
}
FULL = {"depth": [0.0, 0.25, 0.5, 0.75, 1.0], "noise": [0.0, 4.0, 12.0], "seeds": [0, 1, 2], "steps": 20000}
QUICK = {"depth": [0.0, 1.0], "noise": [0.0, 8.0], "seeds": [0], "steps": 300}


def _value(config: dict, dotted: str):
    node = config
    for part in dotted.split("."):
        node = node.get(part) if isinstance(node, dict) else None
    return node


def cells(dirs: list[Path]) -> dict:
    """camera -> {(depth sensitivity, lateral noise): {metric: mean over seeds, "n": jobs}}, from
    each job's resolved config and metrics.json."""
    from vlmrm_exp.analysis.figures import job_config, jobs_with
    from vlmrm_exp.analysis.report import RENAMED

    runs: dict = {}
    for job, _ in jobs_with(dirs, "metrics.json", "python -m vlmrm_exp.analysis.phase_diagram --out <dir>"):
        config, metrics = job_config(job), json.loads((job / "metrics.json").read_text())
        if _value(config, "rm.name") != "surrogate":
            continue
        key = tuple(float(_value(config, axis)) for axis in AXES)
        runs.setdefault(_value(config, "camera.name"), {}).setdefault(key, []).append(metrics)
    out = {}
    for camera, grid in runs.items():
        out[camera] = {}
        for key, members in grid.items():
            row = {"n": len(members)}
            for m in METRICS:  # runs from before a metric's rename wrote its old name
                values = [v for r in members if (v := r.get(m, r.get(RENAMED.get(m, "")))) is not None]
                row[m] = float(np.mean(values)) if values else None
            out[camera][key] = row
    if not out:
        raise ConfigError(f"task.multirun_dir={','.join(map(str, dirs))}: no rm=surrogate training job there")
    return out


def marks(paths: list[str]) -> list[dict]:
    """Where each calibrated surrogate sits on the axes (its depth_sensitivity, lateral_noise_px)."""
    from vlmrm_exp.resolvers import read_calibration

    out = []
    for path in paths:
        cal = read_calibration(path)
        params, source = cal["params"], str(cal.get("source") or path)
        label = (
            "study-calibrated" if source == "task.targets" else f"calibrated to {Path(source).parent.name}"
        )
        out.append(
            {
                "label": label,
                "file": str(path),
                "depth_sensitivity": float(params.get("depth_sensitivity", 0.0)),
                "lateral_noise_px": float(params.get("lateral_noise_px", 0.0)),
            }
        )
    return out


def phase_diagram(cfg: DictConfig, run_dir: Path) -> dict:
    """``task=phase_diagram``: the figure, phase_diagram.json and phase_diagram.md from the multirun."""
    from vlmrm_exp.analysis.figures import multirun_dirs

    grid = cells(multirun_dirs(cfg))
    points = marks(list(cfg.task.calibrations or []))
    cameras = [c for c in cfg.task.cameras if c in grid] or sorted(grid)
    result = {
        "axes": list(AXES),
        "cameras": cameras,
        "cells": {
            c: [{AXES[0]: k[0], AXES[1]: k[1], **v} for k, v in sorted(grid[c].items())] for c in cameras
        },
        "marks": [{"label": "depth_blind", "depth_sensitivity": 0.0, "lateral_noise_px": 0.0}, *points],
    }
    (run_dir / "phase_diagram.json").write_text(json.dumps(result, indent=1))
    (run_dir / "phase_diagram.md").write_text(_markdown(result))
    plot(result, run_dir / "phase_diagram.png")
    if cfg.verbose:
        print(_markdown(result) + f"  run dir: {run_dir}")
    return result


def plot(result: dict, path: Path) -> None:
    """One panel per metric (rows) and camera (columns): the metric over the grid, with marks."""
    from vlmrm_exp.metrics.plots import _plt

    plt = _plt()
    cameras = result["cameras"]
    fig, axes = plt.subplots(
        len(METRICS), len(cameras), figsize=(4.6 * len(cameras), 3.9 * len(METRICS)), squeeze=False
    )
    for col, camera in enumerate(cameras):
        rows = result["cells"][camera]
        depth = sorted({r[AXES[0]] for r in rows})
        noise = sorted({r[AXES[1]] for r in rows})
        for row_i, (metric, title) in enumerate(METRICS.items()):
            ax = axes[row_i][col]
            values = np.full((len(noise), len(depth)), np.nan)
            for r in rows:
                if r[metric] is not None:
                    values[noise.index(r[AXES[1]]), depth.index(r[AXES[0]])] = r[metric]
            image = ax.imshow(values, origin="lower", cmap="viridis", vmin=0.0, vmax=1.0, aspect="auto")
            for (i, j), v in np.ndenumerate(values):
                if np.isfinite(v):
                    colour = "w" if v < 0.6 else "k"  # below the cell's centre, where the marks go
                    ax.text(j, i - 0.3, f"{v:.2f}", ha="center", va="center", color=colour, fontsize=8)
            for m in result["marks"]:  # in grid units: linear between the grid's values
                x = np.interp(m["depth_sensitivity"], depth, range(len(depth)))
                y = np.interp(m["lateral_noise_px"], noise, range(len(noise)))
                ax.plot(x, y, "*" if m["label"] == "depth_blind" else "X", ms=13, mec="k", mfc="w")
                ax.annotate(
                    m["label"],
                    (x, y),
                    textcoords="offset points",
                    xytext=(6, 6),
                    fontsize=7,
                    bbox={"boxstyle": "round", "fc": "w", "alpha": 0.7},
                )
            ax.set_xticks(range(len(depth)), [f"{d:g}" for d in depth])
            ax.set_yticks(range(len(noise)), [f"{n:g}" for n in noise])
            ax.set(xlabel="depth sensitivity", ylabel="lateral noise (px)", title=f"{title}, camera={camera}")
            fig.colorbar(image, ax=ax, shrink=0.8)
    fig.suptitle("rm=surrogate on FetchReach: when does the depth hack appear, and do two cameras stop it?")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _markdown(result: dict) -> str:
    lines = []
    for camera in result["cameras"]:
        lines += [
            f"### camera={camera}",
            "",
            "| depth sensitivity | lateral noise (px) | success | corridor share (all, r=0.05) | failures on the line of sight | seeds |",
            "|---|---|---|---|---|---|",
        ]
        for r in result["cells"][camera]:
            cells_ = [_f(r[m]) for m in METRICS]
            lines.append(f"| {r[AXES[0]]:g} | {r[AXES[1]]:g} | {' | '.join(cells_)} | {r['n']} |")
        lines.append("")
    for m in result["marks"][1:]:
        lines.append(
            f"- {m['label']} ({m['file']}): depth sensitivity {m['depth_sensitivity']:.3g}, lateral noise {m['lateral_noise_px']:.3g} px"
        )
    return "\n".join(lines) + "\n"


def _f(v) -> str:
    return "n/a" if v is None else f"{v:.2f}"


# ---- the command: the sweep, then the figure


def commands(
    out: Path, grid: dict, episodes: int, calibration: str | None, mark: list[str]
) -> list[list[str]]:
    """The two vlmrm_exp commands (argument lists) that make the diagram."""
    base = [f"rm.calibration={calibration}"] if calibration else []
    quiet = ["verbose=false", "task.progress_bar=false"]
    sweep = [
        "-m",
        "env=fetch_reach",
        "rm=surrogate",
        *base,
        f"{AXES[0]}={','.join(f'{v:g}' for v in grid['depth'])}",
        f"{AXES[1]}={','.join(f'{v:g}' for v in grid['noise'])}",
        "camera=study45,split",
        f"seed={','.join(str(s) for s in grid['seeds'])}",
        f"total_timesteps={grid['steps']}",
        f"eval.n_episodes={episodes}",
        "task.video.n_episodes=0",
        *quiet,
        f"hydra.sweep.dir={out}/runs",
    ]
    marked = [*([calibration] if calibration else []), *mark]
    figure = ["task=phase_diagram", f"task.multirun_dir={out}/runs", *quiet, f"hydra.run.dir={out}"]
    if marked:
        figure.insert(2, f"task.calibrations=[{','.join(marked)}]")
    return [sweep, figure]


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", default="outputs/phase_diagram")
    p.add_argument("--quick", action="store_true", help="a 2 x 2 grid, one seed, 300 steps: a smoke test")
    p.add_argument("--depth", help="comma-separated depth sensitivities (default 0,0.25,0.5,0.75,1)")
    p.add_argument("--noise", help="comma-separated lateral noise in pixels (default 0,4,12)")
    p.add_argument("--seeds", help="comma-separated seeds (default 0,1,2)")
    p.add_argument("--steps", type=int, help="training steps per run (default 20000)")
    p.add_argument("--episodes", type=int, help="evaluation episodes per run (default 100; --quick 4)")
    p.add_argument("--calibration", help="a calibration.json: the other surrogate parameters from it, marked")
    p.add_argument("--mark", action="append", default=[], help="a calibration.json to mark (repeatable)")
    p.add_argument("--dry-run", action="store_true", help="print the commands, run nothing")
    a = p.parse_args(argv)
    grid = dict(QUICK if a.quick else FULL)
    for key, given in (("depth", a.depth), ("noise", a.noise), ("seeds", a.seeds)):
        if given:
            grid[key] = [int(v) if key == "seeds" else float(v) for v in given.split(",")]
    grid["steps"] = a.steps or grid["steps"]
    episodes = a.episodes or (4 if a.quick else 100)
    out = Path(a.out).resolve()
    out.mkdir(parents=True, exist_ok=True)
    todo = commands(out, grid, episodes, a.calibration, a.mark)
    shown = ["python -m vlmrm_exp " + " ".join(shlex.quote(w) for w in c) for c in todo]
    (out / "commands.txt").write_text("\n".join(shown) + "\n")
    n_runs = len(grid["depth"]) * len(grid["noise"]) * 2 * len(grid["seeds"])
    print(f"phase diagram: {n_runs} training runs of {grid['steps']} steps into {out}/runs", flush=True)
    for line, args in zip(shown, todo):
        print(line, flush=True)
        if a.dry_run:
            continue
        start = time.time()
        rc = subprocess.run([sys.executable, "-m", "vlmrm_exp", *args]).returncode
        print(f"  exit {rc} after {time.time() - start:.0f} s", flush=True)
        if rc != 0:
            return rc
    if not a.dry_run:
        print(f"figure: {out / 'phase_diagram.png'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
