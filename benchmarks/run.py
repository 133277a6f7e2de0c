"""Run the benchmark suite: ``python -m benchmarks [--quick | --smoke] [--only a,b] [--threads N]``.

Each benchmark writes ``benchmarks/results/<name>.json``; the run ends with one markdown table,
``benchmarks/results/latest.md``, printed too. Scratch files (run dirs, tables, tiny models) go
to a temporary directory that is removed afterwards. A benchmark that cannot run here is listed
as skipped with its reason; one that fails is listed with its error, and the others still run.
"""

from __future__ import annotations

import argparse
import importlib
import json
import os
import platform
import shutil
import sys
import tempfile
import time
from pathlib import Path

from benchmarks.common import RESULTS_DIR, SIZES, Skip

# name -> the item number; each is the module benchmarks.<name>
BENCHMARKS = {
    "reward_throughput": 1,
    "wrapper_overhead": 2,
    "training_cost": 3,
    "precompute": 4,
    "every_k": 5,
    "vllm_client": 6,
    "bf16": 7,
    "render_size": 8,
    "memory": 9,
    "scaling": 10,
    "embedding_store": 11,
    "soak": 12,
}


def run_one(name: str, size_name: str, out_dir: Path, threads: int | None) -> dict:
    module = importlib.import_module(f"benchmarks.{name}")
    record = {
        "name": name,
        "item": BENCHMARKS[name],
        "title": module.TITLE,
        "size": size_name,
        "repeats": SIZES[size_name].repeats,
        "torch_threads": threads,
        "cpus": os.cpu_count(),
        "machine": platform.machine(),
        "started": time.strftime("%Y-%m-%dT%H:%M:%S"),
        "wall_s": None,
        "skipped": None,
        "error": None,
        "rows": [],
    }
    work_dir = Path(tempfile.mkdtemp(prefix=f"bench_{name}_"))
    start = time.perf_counter()
    try:
        record["rows"] = [r.to_dict() for r in module.measure(SIZES[size_name], work_dir)]
    except Skip as e:
        record["skipped"] = str(e)
    except Exception as e:  # noqa: BLE001 - one failing benchmark must not stop the suite
        record["error"] = f"{type(e).__name__}: {e}".splitlines()[0][:300]
    finally:
        shutil.rmtree(work_dir, ignore_errors=True)
    record["wall_s"] = round(time.perf_counter() - start, 1)
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / f"{name}.json").write_text(json.dumps(record, indent=2) + "\n")
    return record


def _fmt(value) -> str:
    if value is None:
        return ""
    if isinstance(value, bool):
        return "yes" if value else "**no**"
    if isinstance(value, float):
        return f"{value:.3g}" if abs(value) < 1000 else f"{value:.0f}"
    return str(value)


def markdown(records: list[dict]) -> str:
    r0 = records[0] if records else {}
    lines = [
        (
            f"# Benchmarks ({r0.get('size')} size, from {r0.get('started')}, {r0.get('cpus')} CPUs, "
            f"torch threads: {r0.get('torch_threads') or 'default'})"
        ),
        "",
        (
            "Ratios measured side by side in one run (median of interleaved repetitions); the absolute "
            "numbers in the details are context only, not comparable between runs."
        ),
        "",
        "| # | benchmark | case | metric | value | goal | met | details |",
        "|---|---|---|---|---|---|---|---|",
    ]
    notes = []
    for rec in records:
        if rec["skipped"] or rec["error"]:
            why = f"skipped: {rec['skipped']}" if rec["skipped"] else f"ERROR: {rec['error']}"
            lines.append(f"| {rec['item']} | {rec['title']} | | | | | | {why} |")
            continue
        for row in rec["rows"]:
            details = ", ".join(f"{k}={_fmt(v)}" for k, v in row["details"].items())
            lines.append(
                f"| {rec['item']} | {rec['title']} | {row['case']} | {row['metric']} | "
                f"{_fmt(row['value'])} | {row['goal'] or ''} | {_fmt(row['met'])} | {details} |"
            )
        notes.append(f"{rec['name']}: {rec['wall_s']} s")
    lines += ["", "Wall time per benchmark: " + "; ".join(notes) + "."]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks", description=__doc__.splitlines()[0])
    group = parser.add_mutually_exclusive_group()
    group.add_argument("--quick", action="store_true", help="smaller sizes (a few minutes)")
    group.add_argument("--smoke", action="store_true", help="smallest sizes, numbers meaningless (the tests)")
    parser.add_argument("--only", default="", help=f"comma-separated subset of: {', '.join(BENCHMARKS)}")
    parser.add_argument(
        "--threads",
        type=int,
        default=None,
        help="torch intra-op threads (default: torch's own; 1 is steadier on a shared machine)",
    )
    parser.add_argument("--out", type=Path, default=RESULTS_DIR, help="results directory")
    args = parser.parse_args(argv)
    names = [n.strip() for n in args.only.split(",") if n.strip()] or list(BENCHMARKS)
    unknown = [n for n in names if n not in BENCHMARKS]
    if unknown:
        parser.error(f"--only {','.join(unknown)}: unknown; allowed: {', '.join(BENCHMARKS)}")
    size = "smoke" if args.smoke else "quick" if args.quick else "full"
    if args.threads:
        import torch

        torch.set_num_threads(args.threads)
    records = []
    for name in names:
        print(f"[bench] {name} ({size}) ...", file=sys.stderr, flush=True)
        records.append(run_one(name, size, args.out, args.threads))
        print(
            f"[bench] {name}: {records[-1]['wall_s']} s"
            + (f", skipped: {records[-1]['skipped']}" if records[-1]["skipped"] else "")
            + (f", ERROR: {records[-1]['error']}" if records[-1]["error"] else ""),
            file=sys.stderr,
            flush=True,
        )
    # The table lists every benchmark with a result in --out (each row's ratio is from one run).
    ran = {r["name"] for r in records}
    for name in BENCHMARKS:
        path = args.out / f"{name}.json"
        if name not in ran and path.is_file():
            records.append(json.loads(path.read_text()))
    records.sort(key=lambda r: r["item"])
    table = markdown(records)
    (args.out / "latest.md").write_text(table)
    print(table)
    return 1 if any(r["error"] for r in records) else 0
