"""Which sign patterns of the Figure 8c offset correlations one corridor can produce.

Final offsets spread along one line through the target (direction ``d``, spread ``s`` along it)
plus isotropic scatter ``sigma`` have, exactly,

    corr(i, j) = d_i d_j s^2 / sqrt((d_i^2 s^2 + sigma^2) (d_j^2 s^2 + sigma^2)),

so corr(x,y) corr(x,z) corr(y,z) = (d_x d_y d_z)^2 s^6 / (...) >= 0 whatever the line's
direction: of the eight sign patterns only the four with an even number of minus signs can
occur. The study's (x-y +0.90, x-z +0.39, y-z -0.49; Section 5.3.3) has product -0.17, so its
offsets were not one clean corridor (docs/departures.md).

``python -m vlmrm_exp.analysis.corridor_signs --out docs/images/corridor_signs.png [--runs DIR ...]``
draws (a) the product over every direction and scatter level, with the study's marked, and
(b) the measured products of training runs (their metrics.json, e.g. experiment=camera_sweep),
labelled by their camera.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

STUDY = {"xy": 0.90, "xz": 0.39, "yz": -0.49}  # Section 5.3.3, Figure 8c
PAIRS = (("xy", 0, 1), ("xz", 0, 2), ("yz", 1, 2))


def line_correlations(direction, spread: float = 1.0, scatter: float = 0.0) -> dict[str, float]:
    """The exact x-y, x-z, y-z correlations of offsets along ``direction`` (any length) with
    standard deviation ``spread`` along it and isotropic ``scatter`` around it."""
    d = np.asarray(direction, float) / np.linalg.norm(direction)
    var = d**2 * spread**2 + scatter**2
    return {name: float(d[i] * d[j] * spread**2 / np.sqrt(var[i] * var[j])) for name, i, j in PAIRS}


def product(corr: dict) -> float:
    return float(np.prod([corr[name] for name, _, _ in PAIRS]))


def camera_label(job: Path, reference: str | None) -> str:
    """The reference view as "<name> az <azimuth> el <elevation>" from the job's config.yaml (a
    camera sweep keeps the view's name and changes its angles); the name alone without one."""
    import yaml

    path = job / "config.yaml"
    view = None
    if path.is_file() and reference:
        views = ((yaml.safe_load(path.read_text()) or {}).get("camera") or {}).get("views") or {}
        view = views.get(reference)
    if not isinstance(view, dict) or "azimuth" not in view:
        return str(reference)
    return f"{reference} az {view['azimuth']:g} el {view['elevation']:g}"


def run_products(dirs: list[Path]) -> list[dict]:
    """Each job's measured correlations (metrics.json's offset_corr_*) and camera, under ``dirs``."""
    rows = []
    for d in dirs:
        for metrics in sorted(Path(d).rglob("metrics.json")):
            m = json.loads(metrics.read_text())
            corr = {name: m.get(f"offset_corr_{name}") for name, _, _ in PAIRS}
            if None in corr.values():
                continue
            rows.append(
                {
                    "job": metrics.parent.name,
                    "camera": camera_label(metrics.parent, m.get("reference_camera")),
                    **corr,
                    "product": product(corr),
                }
            )
    return rows


def figure(out: Path, runs: list[dict], n: int = 4000, seed: int = 0) -> dict:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rng = np.random.default_rng(seed)
    directions = rng.normal(size=(n, 3))
    scatters = rng.uniform(0.0, 2.0, n)
    products = np.array([product(line_correlations(d, 1.0, s)) for d, s in zip(directions, scatters)])
    study = product(STUDY)
    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4))
    a.hist(products, bins=60, color="tab:blue", alpha=0.8, label="one corridor, any direction and scatter")
    a.axvline(study, color="tab:red", lw=2, label=f"the study's Figure 8c: {study:.2f}")
    a.set_xlabel("corr(x,y) * corr(x,z) * corr(y,z)")
    a.set_ylabel("directions drawn")
    a.set_title("(a) a single corridor: the product is never negative")
    a.legend(fontsize=8)
    if runs:
        labels = sorted({str(r["camera"]) for r in runs})
        for k, label in enumerate(labels):
            ys = [r["product"] for r in runs if str(r["camera"]) == label]
            b.scatter([k] * len(ys), ys, s=30)
        b.set_xticks(range(len(labels)), labels, rotation=30, fontsize=8)
    b.axhline(study, color="tab:red", lw=2, label="the study")
    b.axhline(0.0, color="grey", lw=0.8)
    b.set_ylabel("measured product of the three correlations")
    b.set_title("(b) our training runs (metrics.json)")
    b.legend(fontsize=8)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    summary = {"min_single_corridor_product": float(products.min()), "study_product": study, "runs": runs}
    out.with_suffix(".json").write_text(json.dumps(summary, indent=1))
    return summary


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m vlmrm_exp.analysis.corridor_signs", description=__doc__.splitlines()[0]
    )
    parser.add_argument("--out", type=Path, required=True, help="the figure's path (.png); a .json beside it")
    parser.add_argument(
        "--runs", type=Path, nargs="*", default=[], help="multirun dirs whose jobs' metrics.json to plot"
    )
    args = parser.parse_args(argv)
    summary = figure(args.out, run_products(args.runs))
    print(
        f"single corridor: product >= {summary['min_single_corridor_product']:.3g}; the study's {summary['study_product']:.3f}; {len(summary['runs'])} runs -> {args.out}"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
