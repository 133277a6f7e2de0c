"""The package's shape: imports run one way down the data flow, and functions stay readable.

The import graph is read from the source (``import`` statements anywhere in a file, function
bodies included: a late import hides a cycle from import time, not from the design).
"""

from __future__ import annotations

import ast
from collections import defaultdict
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "vlmrm_exp"
MAX_FUNCTION_LINES = 60


def modules() -> dict[str, Path]:
    out = {}
    for path in PACKAGE.rglob("*.py"):
        parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = path
    return out


def import_graph() -> dict[str, set[str]]:
    """module -> the package's modules it imports (a name imported from a module counts for the
    module, or for the submodule when the name is one)."""
    mods = modules()

    def owner(name: str) -> str | None:
        while name and name not in mods:
            name = name.rpartition(".")[0]
        return name or None

    edges: dict[str, set[str]] = defaultdict(set)
    for mod, path in mods.items():
        package = mod if path.name == "__init__.py" else mod.rpartition(".")[0]
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    up = package.split(".")[: len(package.split(".")) - node.level + 1]
                    base = ".".join(up + ([base] if base else []))
                names = [f"{base}.{a.name}" for a in node.names] + [base]
            else:
                continue
            for name in names:
                target = owner(name) if name.startswith("vlmrm_exp") else None
                if target and target != mod:
                    edges[mod].add(target)
                    break  # the most specific module this statement imports
    return edges


def unit(mod: str) -> str:
    """The top-level unit: vlmrm_exp.rewards.vlm.model -> rewards, vlmrm_exp.run -> run."""
    parts = mod.split(".")
    return parts[1] if len(parts) > 1 else parts[0]


def cycles(edges: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan)."""
    index, low, stack, on, out = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in edges.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in list(edges):
        if v not in index:
            visit(v)
    return out


def test_no_import_cycle_between_files():
    assert cycles(import_graph()) == []


def test_no_two_way_import_between_units():
    units: dict[str, set[str]] = defaultdict(set)
    for a, targets in import_graph().items():
        for b in targets:
            if unit(a) != unit(b):
                units[unit(a)].add(unit(b))
    two_way = sorted({tuple(sorted((a, b))) for a in units for b in units[a] if a in units.get(b, ())})
    assert two_way == []


# The units bottom to top, as docs/architecture.md draws them: a unit imports only units of lower
# layers, so metrics that training and evaluation use sit below them, and analysis above both.
LAYERS = [
    {"errors", "schemas", "paths", "device", "compat"},
    {"vec_env", "manifest", "launchers", "resolvers"},  # resolvers: ${calibrated:...}
    {"vlmrm_exp", "presets", "tracking", "envs"},  # vlmrm_exp: the package's __init__
    {"metrics", "render"},
    {"rewards"},
    {"config", "testing"},  # testing: test-only models (rm=vlm_scripted), above the interfaces they implement
    {"wrappers"},
    {"learn", "evaluate"},
    {"video", "analysis"},
    {"run"},
    {"__main__"},
]


def layer_violations(edges: dict[str, set[str]]) -> list[str]:
    layer = {u: i for i, units in enumerate(LAYERS) for u in units}
    bad = []
    for a, targets in edges.items():
        for b in targets:
            ua, ub = unit(a), unit(b)
            if ua != ub and layer.get(ub, len(LAYERS)) >= layer.get(ua, -1):
                bad.append(f"{a} imports {b}")
    return sorted(bad)


def test_every_unit_has_a_layer_and_imports_only_lower_layers():
    assert {unit(m) for m in modules()} - set().union(*LAYERS) == set()
    assert layer_violations(import_graph()) == []


# Private attributes the package sets on other libraries' objects for its own use (not their API).
OWN_PRIVATE_ATTRIBUTES = {"_vlmrm_goal"}  # envs/adapters.py: MiniGrid's goal cell, kept on its grid


def private_accesses(mod: str, path: Path) -> list[str]:
    """``x._name`` where x is not self/cls (another object's private attribute), and
    ``from library import _name``."""
    found = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and not (node.module or "").startswith("vlmrm_exp"):
            found += [f"{mod}:{node.lineno} import {a.name}" for a in node.names if a.name.startswith("_")]
        if isinstance(node, ast.Attribute) and node.attr.startswith("_") and not node.attr.startswith("__"):
            owner = node.value
            if isinstance(owner, ast.Name) and owner.id in ("self", "cls"):
                continue
            if node.attr in OWN_PRIVATE_ATTRIBUTES or node.attr == "_target_":  # Hydra's public key
                continue
            found.append(f"{mod}:{node.lineno} .{node.attr}")
    return found


def test_private_apis_of_dependencies_are_used_in_compat_alone():
    outside = [
        hit
        for mod, path in modules().items()
        if mod != "vlmrm_exp.compat"
        for hit in private_accesses(mod, path)
    ]
    assert outside == []
    assert private_accesses("vlmrm_exp.compat", PACKAGE / "compat.py")  # the scan sees what compat does


def test_compat_was_written_for_the_installed_versions(caplog):
    """The pins in pyproject.toml are the versions compat.py was written for; another version
    warns once per use, naming it."""
    import logging

    from vlmrm_exp import compat

    compat._checked.cache_clear()
    with caplog.at_level(logging.WARNING, logger="vlmrm_exp"):
        for distribution in compat.WRITTEN_FOR:
            compat._checked(distribution, "a test")
    assert caplog.records == []
    compat.WRITTEN_FOR["torch"] = "1.0"
    try:
        with caplog.at_level(logging.WARNING, logger="vlmrm_exp"):
            compat._checked("torch", "module_view")
            compat._checked("torch", "module_view")
    finally:
        compat.WRITTEN_FOR["torch"] = "2.14"
        compat._checked.cache_clear()
    assert [r.getMessage().split(", installed")[0] for r in caplog.records] == [
        "vlmrm_exp.compat.module_view uses private API of torch 1.0"
    ]


def test_the_checks_find_what_they_look_for():
    """The cycle finder on a known graph, so that an empty answer above means something."""
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    upward = {
        "vlmrm_exp.learn.hack_monitor": {"vlmrm_exp.analysis.report"},
        "vlmrm_exp.render": {"vlmrm_exp.metrics"},
    }
    assert layer_violations(upward) == [
        "vlmrm_exp.learn.hack_monitor imports vlmrm_exp.analysis.report",
        "vlmrm_exp.render imports vlmrm_exp.metrics",  # the same layer: neither may import the other
    ]
    graph = import_graph()
    assert "vlmrm_exp.rewards.base" in graph["vlmrm_exp.rewards.cache"]  # a plain import is seen
    assert "vlmrm_exp.render" in graph["vlmrm_exp.rewards.scorer"]  # so is one inside a function


def test_no_function_longer_than_the_limit():
    long = []
    for mod, path in modules().items():
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                length = node.end_lineno - node.lineno + 1
                if length > MAX_FUNCTION_LINES:
                    long.append(f"{mod}.{node.name}: {length} lines")
    assert long == []


@pytest.mark.slow  # trains and resumes: the slow tier (make test-slow)
def test_a_new_env_is_its_adapter_and_one_config_file(tmp_path):
    """MountainCarContinuous was added that way: the package names it in its adapter registry
    (and, optionally, in the report card's scripted experts: an env without one gets random
    rollouts), conf/ in conf/env/mountain_car.yaml alone, and it trains with a state and a pixel model."""
    from tests.conftest import compose
    from vlmrm_exp.run import run

    conf = PACKAGE.parent / "conf"
    assert sorted(p for p in PACKAGE.rglob("*.py") if "mountain_car" in p.read_text()) == [
        PACKAGE / "envs" / "adapters.py",
        PACKAGE / "envs" / "experts.py",
    ]
    assert [p.relative_to(conf) for p in conf.rglob("*.yaml") if "mountain_car" in p.read_text()] == [
        Path("env/mountain_car.yaml")
    ]
    # 256: a whole number of the tuned SAC's rollouts (train_freq 32 steps per env)
    truth = run(compose(["env=mountain_car", "total_timesteps=256", "eval.n_episodes=2"]), tmp_path / "gt")
    assert truth["rm_return_mean"] == truth["gt_return_mean"] and truth["rm_calls"] == 256
    pixels = run(
        compose(["env=mountain_car", "rm=clip_tiny", "total_timesteps=256", "eval.n_episodes=0"]),
        tmp_path / "clip",
    )
    assert pixels["rm_calls"] == 256 and pixels["rm/image_forwards"] == 128  # 2 envs: one forward per step


@pytest.mark.slow  # subprocess, multirun or long: the slow tier (make test-slow)
def test_an_installed_package_runs_from_another_directory(tmp_path):
    """``pip install .`` (not editable) then a run from elsewhere: the configs and model files come
    from the package, not from the source tree, and outputs land under the directory run from."""
    import os
    import subprocess
    import sys

    site, elsewhere = tmp_path / "site", tmp_path / "elsewhere"
    elsewhere.mkdir()
    subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "install",
            "-q",
            "--no-deps",
            "--no-build-isolation",
            "--target",
            str(site),
            str(PACKAGE.parent),
        ],
        check=True,
        capture_output=True,
    )
    env = {**os.environ, "PYTHONPATH": str(site)}

    def python(*args):
        out = subprocess.run([sys.executable, *args], cwd=elsewhere, env=env, capture_output=True, text=True)
        assert out.returncode == 0, out.stderr[-2000:]
        return out.stdout

    assert python("-c", "import vlmrm_exp; print(vlmrm_exp.__file__)").strip() == str(
        site / "vlmrm_exp" / "__init__.py"
    )
    assert "CartPole-v1" in python("-m", "vlmrm_exp", "env=cartpole", "--cfg", "job")
    python(
        "-m",
        "vlmrm_exp",
        "env=cartpole",
        "rm=clip_tiny",
        "total_timesteps=200",
        "eval.n_episodes=2",
        "verbose=false",
        "hydra.run.dir=run",
    )
    metrics = (elsewhere / "run" / "metrics.json").read_text()
    assert '"total_timesteps": 200' in metrics
