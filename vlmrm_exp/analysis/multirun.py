"""Turn a Hydra multirun dir into rows (one per job: its overrides and its result JSON) and
into tables grouped over seeds. The camera, prompt and alpha reports build on this."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import yaml


def collect(multirun_dir: str | Path, result_file: str = "metrics.json") -> list[dict]:
    """One row per job dir that has ``result_file``: {override key: value, ..., metric: value}."""
    rows = []
    for job in sorted(Path(multirun_dir).iterdir()):
        result, overrides = job / result_file, job / ".hydra" / "overrides.yaml"
        if not result.is_file():
            continue
        row = {"job": job.name}
        if overrides.is_file():
            for item in yaml.safe_load(overrides.read_text()) or []:
                key, _, value = item.lstrip("+~").partition("=")
                row[key] = value
        row.update(
            {k: v for k, v in json.loads(result.read_text()).items() if not isinstance(v, (dict, list))}
        )
        rows.append(row)
    return rows


def group(rows: list[dict], by: list[str], metrics: list[str]) -> list[dict]:
    """Mean and spread (std over jobs, usually seeds) of each metric per combination of ``by``."""
    groups: dict[tuple, list[dict]] = {}
    for r in rows:
        groups.setdefault(tuple(r.get(k, "") for k in by), []).append(r)
    out = []
    for key, members in groups.items():
        g = dict(zip(by, key))
        g["n"] = len(members)
        for m in metrics:
            vals = np.array([float(r[m]) for r in members if r.get(m) is not None], dtype=float)
            g[m] = float(vals.mean()) if len(vals) else None
            g[f"{m}_std"] = float(vals.std()) if len(vals) else None
        out.append(g)
    return out


def write_tables(rows: list[dict], path_stem: Path, columns: list[str]) -> str:
    """Write ``<stem>.csv`` and ``<stem>.md``; return the markdown."""
    path_stem = Path(path_stem)
    with open(path_stem.with_suffix(".csv"), "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=columns, extrasaction="ignore")
        w.writeheader()
        w.writerows(rows)

    def fmt(v):
        return "" if v is None else f"{v:.3f}" if isinstance(v, float) else str(v)

    lines = ["| " + " | ".join(columns) + " |", "|" + "---|" * len(columns)]
    lines += ["| " + " | ".join(fmt(r.get(c)) for c in columns) + " |" for r in rows]
    md = "\n".join(lines) + "\n"
    path_stem.with_suffix(".md").write_text(md)
    return md
