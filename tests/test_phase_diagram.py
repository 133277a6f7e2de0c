"""The phase diagram: task=phase_diagram averages each grid cell over its seeds, per camera, from the
jobs' own config.yaml and metrics.json, skips jobs of other reward models, and marks depth_blind
and each calibrated surrogate where their parameters put them; the command's sweep composes."""

from __future__ import annotations

import json

import pytest
import yaml

from tests.conftest import compose
from tests.test_docs import points
from vlmrm_exp.analysis.phase_diagram import FULL, QUICK, commands
from vlmrm_exp.config import validate
from vlmrm_exp.run import run


def _job(root, name, rm, camera, depth, noise, seed, success, corridor):
    job = root / name
    job.mkdir(parents=True)
    config = {
        "rm": {"name": rm, "depth_sensitivity": depth, "lateral_noise_px": noise},
        "camera": {"name": camera},
    }
    (job / "config.yaml").write_text(yaml.safe_dump({**config, "seed": seed}))
    # the first job writes the metric's name from before its rename (corridor_share_all)
    key = "corridor_share_all" if name.startswith("0_") else "corridor_share_0_05"
    (job / "metrics.json").write_text(json.dumps({"success_rate": success, key: corridor}))


def test_the_diagram_reads_metrics_an_evaluation_writes():
    """Its metrics are keys of the hacking metrics (plus success_rate, which evaluation adds)."""
    import numpy as np

    from vlmrm_exp.analysis.phase_diagram import METRICS
    from vlmrm_exp.envs.cameras import Camera
    from vlmrm_exp.metrics.hacking import hacking_metrics

    front = Camera.from_dict(
        "front", {"azimuth": 180.0, "elevation": -20.0, "distance": 1.6, "lookat": [1.3, 0.75, 0.55]}
    )
    written = hacking_metrics(np.array([[0.1, 0, 0], [0, 0.2, 0]]), np.ones((2, 3)), front, 0.05)
    assert set(METRICS) - {"success_rate"} <= set(written)


def test_each_cell_is_its_seeds_mean_per_camera_with_the_marks(tmp_path):
    runs = tmp_path / "runs"
    # (camera, depth, noise, seed, success, corridor); 8 jobs, one of another model
    jobs = [
        ("study45", 0, 0, 0, 0.1, 0.9),
        ("study45", 0, 0, 1, 0.3, 0.7),
        ("study45", 1, 0, 0, 0.8, 0.2),
        ("study45", 0, 8, 0, 0.05, 0.6),
        ("study45", 1, 8, 0, 0.5, None),
        ("split", 0, 0, 0, 0.4, 0.5),
        ("split", 1, 8, 0, 0.6, 0.1),
    ]
    for k, (camera, depth, noise, seed, success, corridor) in enumerate(jobs):
        _job(runs, f"{k}_job", "surrogate", camera, depth, noise, seed, success, corridor)
    _job(runs, "9_job", "depth_blind", "study45", None, None, 0, 1.0, 1.0)  # not on the axes
    cal = tmp_path / "cal" / "calibration.json"
    cal.parent.mkdir()
    cal.write_text(
        json.dumps({"source": "task.targets", "params": {"depth_sensitivity": 0.25, "lateral_noise_px": 4.0}})
    )
    overrides = ["task=phase_diagram", f"task.multirun_dir={runs}", f"task.calibrations=[{cal}]"]
    result = run(compose(overrides), tmp_path / "figure")
    assert result["cameras"] == ["study45", "split"]
    study = {(c["rm.depth_sensitivity"], c["rm.lateral_noise_px"]): c for c in result["cells"]["study45"]}
    assert set(study) == {(0.0, 0.0), (1.0, 0.0), (0.0, 8.0), (1.0, 8.0)}
    assert study[(0.0, 0.0)]["n"] == 2
    assert study[(0.0, 0.0)]["success_rate"] == pytest.approx((0.1 + 0.3) / 2)
    assert study[(0.0, 0.0)]["corridor_share_0_05"] == pytest.approx((0.9 + 0.7) / 2)
    assert study[(1.0, 8.0)]["corridor_share_0_05"] is None and study[(1.0, 8.0)]["success_rate"] == 0.5
    split = {(c["rm.depth_sensitivity"], c["rm.lateral_noise_px"]): c for c in result["cells"]["split"]}
    assert split == {
        (0.0, 0.0): {
            "rm.depth_sensitivity": 0.0,
            "rm.lateral_noise_px": 0.0,
            "n": 1,
            "success_rate": 0.4,
            "corridor_share_0_05": 0.5,
            "corridor_fraction_failures": None,
        },
        (1.0, 8.0): {
            "rm.depth_sensitivity": 1.0,
            "rm.lateral_noise_px": 8.0,
            "n": 1,
            "success_rate": 0.6,
            "corridor_share_0_05": 0.1,
            "corridor_fraction_failures": None,
        },
    }
    assert result["marks"] == [
        {"label": "depth_blind", "depth_sensitivity": 0.0, "lateral_noise_px": 0.0},
        {"label": "study-calibrated", "file": str(cal), "depth_sensitivity": 0.25, "lateral_noise_px": 4.0},
    ]
    assert (tmp_path / "figure" / "phase_diagram.png").stat().st_size > 10_000
    md = (tmp_path / "figure" / "phase_diagram.md").read_text().splitlines()
    assert "| 0 | 0 | 0.20 | 0.80 | n/a | 2 |" in md and "| 1 | 8 | 0.50 | n/a | n/a | 1 |" in md


@pytest.mark.parametrize("grid", [FULL, QUICK])
def test_the_commands_compose(grid, tmp_path):
    """Each point of the sweep (the grid's depth x noise x camera x seed) and the figure command."""
    sweep, figure = commands(tmp_path, grid, 4, str(tmp_path / "c.json"), [])
    (tmp_path / "c.json").write_text(json.dumps({"params": {"saturation_px": 12.0}}))
    assert sum(1 for _ in points(("python", "-m", "vlmrm_exp", *sweep), set())) >= 2  # camera: both
    for point in points(("python", "-m", "vlmrm_exp", *sweep), set()):
        cfg = compose(point)
        validate(cfg)
        assert cfg.rm.name == "surrogate" and cfg.rm.saturation_px == 12.0  # the rest from the calibration
    n_points = len(grid["depth"]) * len(grid["noise"]) * 2 * len(grid["seeds"])
    assert n_points == (90 if grid is FULL else 8)
    assert compose(figure).task.calibrations == [str(tmp_path / "c.json")]
