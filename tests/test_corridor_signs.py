"""The corridor sign argument: the closed form of one line's correlations against offsets drawn
along that line (the oracle: numpy's own corrcoef), and the product that cannot be negative."""

from __future__ import annotations

import json

import numpy as np
import pytest

from vlmrm_exp.analysis.corridor_signs import STUDY, line_correlations, main, product, run_products
from vlmrm_exp.metrics.hacking import offset_correlations


@pytest.mark.parametrize("direction", [(1.0, -1.0, 0.3), (0.2, 0.9, -0.4), (-0.7, -0.1, -0.7)])
def test_the_closed_form_is_what_offsets_along_a_line_give(direction):
    rng = np.random.default_rng(0)
    d = np.asarray(direction) / np.linalg.norm(direction)
    offsets = rng.normal(size=(200_000, 1)) * 0.05 * d + rng.normal(size=(200_000, 3)) * 0.02
    measured = offset_correlations(offsets)
    exact = line_correlations(direction, spread=0.05, scatter=0.02)
    for name in ("xy", "xz", "yz"):
        assert measured[f"offset_corr_{name}"] == pytest.approx(exact[name], abs=0.01)


def test_one_corridor_never_gives_a_negative_product_and_the_studys_is():
    rng = np.random.default_rng(1)
    products = [product(line_correlations(rng.normal(size=3), 1.0, s)) for s in rng.uniform(0, 2, 2000)]
    assert min(products) >= 0.0
    assert product(STUDY) == pytest.approx(0.90 * 0.39 * -0.49)
    # without scatter the line is exact: correlations are the signs of d_i d_j
    assert line_correlations((1, -2, 3)) == pytest.approx({"xy": -1.0, "xz": 1.0, "yz": -1.0})


def test_the_figure_reads_runs_and_marks_the_study(tmp_path):
    job = tmp_path / "sweep" / "0_cam"
    job.mkdir(parents=True)
    m = {
        "offset_corr_xy": -0.99,
        "offset_corr_xz": 0.95,
        "offset_corr_yz": -0.95,
        "reference_camera": "study45",
    }
    job.joinpath("metrics.json").write_text(json.dumps(m))
    (row,) = run_products([tmp_path / "sweep"])
    assert row["product"] == pytest.approx(-0.99 * 0.95 * -0.95) and row["camera"] == "study45"
    views = {"camera": {"views": {"study45": {"azimuth": 225.0, "elevation": -40.0, "distance": 2.5}}}}
    job.joinpath("config.yaml").write_text(json.dumps(views))  # JSON is YAML
    assert run_products([tmp_path / "sweep"])[0]["camera"] == "study45 az 225 el -40"
    assert main(["--out", str(tmp_path / "fig.png"), "--runs", str(tmp_path / "sweep")]) == 0
    summary = json.loads((tmp_path / "fig.json").read_text())
    assert (tmp_path / "fig.png").stat().st_size > 10_000 and summary["study_product"] < 0
    assert summary["min_single_corridor_product"] >= 0 and len(summary["runs"]) == 1
