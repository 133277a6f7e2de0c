"""Mutation testing of the trust-critical modules, each against its own targeted tests (mutmut 3).

    python scripts/mutation.py                      # every module below
    python scripts/mutation.py wrappers gt_mix      # some of them
    python scripts/mutation.py --list               # the modules and their tests

mutmut reads its configuration from the directory it runs in, and a run mutates one set of files
against one set of tests. So each module gets a scratch project of its own,
``.mutation/<name>/``: links to the package, the tests, the configs and pyproject.toml, plus the
``setup.cfg`` that names the one file to mutate and its tests. mutmut copies it into
``.mutation/<name>/mutants/``, runs the tests once for coverage (which test reaches which
function), then runs each mutant against the tests that reach the mutated function (``-x``,
forked from a process that collected the tests, so no mutant pays for the imports).

At the end it prints a table: per module, mutants killed, survived, without a covering test,
timed out, and the kill rate (killed + timeout over tested). The survivors are listed in
``.mutation/<name>/survivors.txt``; ``cd .mutation/<name> && python -m mutmut show <mutant>``
prints one's diff. Needs the ``mutation`` extra (``pip install -e '.[mutation]'``).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
WORK = REPO / ".mutation"

# module -> (file to mutate, its targeted tests). Tests slower than the module's mutants are worth
# are left out (test_compositions' hypothesis sweep, the taxi tables, the CLI subprocess ones).
MODULES: dict[str, tuple[str, list[str]]] = {
    "wrappers": (
        "vlmrm_exp/wrappers.py",
        [
            "tests/test_mutants.py",
            "tests/test_pipeline.py",
            "tests/test_resume_stateful.py",
            "tests/test_compositions.py::test_every_k_fill_gives_the_documented_reward_at_each_step",
        ],
    ),
    "cache": (
        "vlmrm_exp/rewards/cache.py",
        [
            "tests/test_mutants.py",
            "tests/test_resume_stateful.py::test_frame_cache_resumes_with_its_entries",
            "tests/test_trust.py",
            "tests/test_config.py::test_bad_config_is_one_clear_error",
        ],
    ),
    "table": ("vlmrm_exp/rewards/table.py", ["tests/test_tables.py", "-k", "not taxi"]),
    "ensemble": ("vlmrm_exp/rewards/ensemble.py", ["tests/test_ensemble.py", "tests/test_trust.py"]),
    "gt_mix": (
        "vlmrm_exp/rewards/gt_mix.py",
        [
            "tests/test_mutants.py",
            "tests/test_ensemble.py",
            "tests/test_trust.py",
            "tests/test_config.py::test_bad_config_is_one_clear_error",
        ],
    ),
    "run_state": (
        "vlmrm_exp/learn/run_state.py",
        [
            "tests/test_resume_stateful.py",
            "tests/test_checkpoint.py::test_sac_fetch_reach_resumed_mid_episode_is_bitwise_the_uninterrupted_run",
            "tests/test_checkpoint.py::test_on_policy_cartpole_resumed_mid_rollout_is_bitwise_the_uninterrupted_run",
            "tests/test_checkpoint.py::test_reward_model_lost_checkpoints_and_resumes",
            "tests/test_trust.py",
        ],
    ),
    "checkpoint": (
        "vlmrm_exp/learn/checkpoint.py",
        [
            "tests/test_checkpoint.py",
            "-k",
            "not sigterm and not corrupt and not subproc",  # the CLI subprocesses import the original
        ],
    ),
    "config": (
        "vlmrm_exp/config.py",
        ["tests/test_config.py", "-k", "not exit_2 and not command_line and not cfg_job"],
    ),
}


# mutmut's fork server handles SIGTERM with os._exit(0) after SIGKILLing its other workers, and
# each mutant's process inherits that handler. The resume tests stop runs with a SIGTERM, which
# the run hands on to the handler it found (submitit's, on a cluster) once the checkpoint is
# written: under mutmut that would end the mutant's tests with exit 0, "survived", and kill the
# mutants running beside it. Each test process starts with the default handler instead.
PLUGIN = "mutmut_sigterm"
PLUGIN_SOURCE = '''"""pytest plugin of scripts/mutation.py: the default SIGTERM handler in mutmut's workers."""

import signal


def pytest_configure(config):
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
'''


def _setup_cfg(target: str, tests: list[str]) -> str:
    lines = "\n    ".join(tests)
    return f"""[mutmut]
source_paths = vlmrm_exp
only_mutate = {target}
also_copy =
    conf
    vlmrm_exp/conf
    {PLUGIN}.py
pytest_add_cli_args_test_selection =
    {lines}
pytest_add_cli_args =
    -p
    no:cacheprovider
    -p
    {PLUGIN}
# torch is not fork-safe once it has run: fork each mutant from a server that only collected
process_isolation = forkserver
use_git_change_detection = false
"""


def _scratch(name: str, target: str, tests: list[str], keep: bool) -> Path:
    root = WORK / name
    if root.exists() and not keep:
        shutil.rmtree(root)
    root.mkdir(parents=True, exist_ok=True)
    for entry in ("vlmrm_exp", "tests", "conf", "pyproject.toml"):
        link = root / entry
        if not link.is_symlink():
            link.symlink_to(REPO / entry)
    (root / "setup.cfg").write_text(_setup_cfg(target, tests))
    (root / f"{PLUGIN}.py").write_text(PLUGIN_SOURCE)
    return root


def _mutmut(root: Path, *args: str, log=None) -> subprocess.CompletedProcess:
    env = dict(os.environ, MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"))
    env.setdefault("HF_HUB_OFFLINE", "1")
    env.setdefault("WANDB_MODE", "offline")
    return subprocess.run(
        [sys.executable, "-m", "mutmut", *args],
        cwd=root,
        env=env,
        stdout=log if log is not None else subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        check=False,
    )


def run_module(name: str, max_children: int, keep: bool) -> dict:
    target, tests = MODULES[name]
    root = _scratch(name, target, tests, keep)
    start = time.time()
    with open(root / "mutmut.log", "w") as log:
        ran = _mutmut(root, "run", "--max-children", str(max_children), log=log)
    row = {"module": target, "seconds": round(time.time() - start), "exit": ran.returncode}
    _mutmut(root, "export-cicd-stats")
    stats_file = root / "mutants" / "mutmut-cicd-stats.json"
    if ran.returncode != 0 or not stats_file.exists():
        row["error"] = f"mutmut exited {ran.returncode}; see {root / 'mutmut.log'}"
        return row
    row.update(json.loads(stats_file.read_text()))
    survivors = _mutmut(root, "results").stdout
    (root / "survivors.txt").write_text(survivors)
    return row


def table(rows: list[dict]) -> str:
    head = f"{'module':34} {'mutants':>7} {'killed':>6} {'survived':>8} {'no tests':>8} {'timeout':>7} {'kill rate':>9} {'time':>6}"
    out = [head, "-" * len(head)]
    for r in rows:
        if "error" in r:
            out.append(f"{r['module']:34} {r['error']}")
            continue
        killed, timeout, survived = r.get("killed", 0), r.get("timeout", 0), r.get("survived", 0)
        tested = killed + timeout + survived + r.get("suspicious", 0)
        rate = f"{100 * (killed + timeout) / tested:.1f}%" if tested else "-"
        out.append(
            f"{r['module']:34} {r.get('total', 0):>7} {killed:>6} {survived:>8} {r.get('no_tests', 0):>8} "
            f"{timeout:>7} {rate:>9} {r['seconds']:>5}s"
        )
    return "\n".join(out)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("modules", nargs="*", help=f"some of: {', '.join(MODULES)} (default: all)")
    parser.add_argument("--max-children", type=int, default=2, help="mutants run in parallel (default 2)")
    parser.add_argument("--keep", action="store_true", help="reuse earlier results in .mutation/<name>/")
    parser.add_argument("--list", action="store_true", help="print the modules and their tests")
    args = parser.parse_args(argv)
    if args.list:
        for name, (target, tests) in MODULES.items():
            print(f"{name:10} {target}\n{'':10} {' '.join(tests)}")
        return 0
    unknown = [m for m in args.modules if m not in MODULES]
    if unknown:
        parser.error(f"unknown module(s) {', '.join(unknown)}; allowed: {', '.join(MODULES)}")
    try:
        import mutmut  # noqa: F401
    except ImportError:
        parser.error("mutmut is not installed: pip install -e '.[mutation]'")
    rows = []
    for name in args.modules or list(MODULES):
        print(f"mutating {MODULES[name][0]} ...", flush=True)
        rows.append(run_module(name, args.max_children, args.keep))
        print(table(rows[-1:]).splitlines()[-1], flush=True)
    print()
    print(table(rows))
    (WORK / "kill_rates.json").write_text(json.dumps(rows, indent=2))
    return 1 if any("error" in r for r in rows) else 0


if __name__ == "__main__":
    sys.exit(main())
