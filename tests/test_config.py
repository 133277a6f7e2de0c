"""Every config option composes, cheaply; bad input fails with one clear line before any work."""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.conftest import CONF_DIR, compose
from vlmrm_exp.config import ConfigError, validate

GROUPS = ["env", "camera", "rm", "prompt", "few_shot", "algo", "task", "logger"]


def options(group: str) -> list[str]:
    return sorted(p.stem for p in (Path(CONF_DIR) / group).glob("*.yaml"))


@pytest.mark.parametrize("group", GROUPS)
def test_every_group_option_composes(group):
    assert options(group), f"conf/{group} is empty"
    for option in options(group):
        overrides = [f"{group}={option}"]
        if group == "camera" or group == "rm":
            overrides.append("env=fetch_reach")
        cfg = compose(overrides)
        assert cfg[group].name == option


def test_env_picks_its_own_defaults():
    cfg = compose(["env=cartpole"])
    assert (cfg.algo.name, cfg.rm.name, cfg.camera.name, cfg.prompt.name) == ("a2c", "ground_truth", "fixed", "cartpole")
    cfg = compose([])
    assert (cfg.env.id, cfg.algo.name, cfg.rm.name, cfg.camera.name) == ("FetchReach-v4", "sac", "depth_blind", "front")
    # The command line wins over the env's defaults.
    assert compose(["env=cartpole", "algo=ppo"]).algo.name == "ppo"


def test_compose_imports_no_heavy_library():
    """--cfg job and config checks must stay instant: no torch/SB3/mujoco import at compose time."""
    code = ("import sys; from tests.conftest import compose; from vlmrm_exp.config import validate; "
            "validate(compose([])); heavy = [m for m in ('torch', 'stable_baselines3', 'mujoco', 'open_clip', "
            "'transformers') if m in sys.modules]; print(heavy); assert not heavy, heavy")
    subprocess.run([sys.executable, "-c", code], check=True, cwd=Path(CONF_DIR).parent)


def test_cfg_job_is_fast():
    start = time.time()
    out = subprocess.run([sys.executable, "-m", "vlmrm_exp", "env=fetch_reach", "rm=gemma3", "camera=random", "--cfg", "job"],
                         capture_output=True, text=True, cwd=Path(CONF_DIR).parent)
    assert out.returncode == 0, out.stderr
    assert "FetchReach-v4" in out.stdout and "google/gemma-3-27b-it" in out.stdout
    assert time.time() - start < 10


BAD = [
    (["seed=abc"], "seed='abc'"),
    (["total_timesteps=0"], "total_timesteps=0"),
    (["env=cartpole", "camera=front"], "camera=front"),
    (["algo=ddpg_her"], "algo=ddpg_her"),
    (["env=cartpole", "rm=depth_blind"], "rm=depth_blind"),
    (["env=cartpole", "algo=sac"], "algo=sac"),
    (["rm.every_k=0"], "rm.every_k=0"),
    (["rm.fill=sideways"], "rm.fill='sideways'"),
    (["env.vec_env=threads"], "env.vec_env='threads'"),
    (["+rm.bogus=1"], "rm.bogus"),
]


@pytest.mark.parametrize("overrides,names", BAD)
def test_bad_config_is_one_clear_error(overrides, names):
    with pytest.raises(ConfigError) as e:
        validate(compose(overrides))
    assert names in str(e.value) and "\n" not in str(e.value)


def test_bad_input_on_the_command_line_exits_before_work(tmp_path):
    run_dir = tmp_path / "run"
    out = subprocess.run([sys.executable, "-m", "vlmrm_exp", "env=cartpole", "camera=side",
                          f"hydra.run.dir={run_dir}"], capture_output=True, text=True, cwd=Path(CONF_DIR).parent)
    assert out.returncode == 2
    lines = [line for line in out.stderr.splitlines() if line.startswith("config error")]
    assert lines == ["config error: camera=side: env=cartpole has no MuJoCo camera; allowed: camera=fixed"]
    assert not (run_dir / "config.yaml").exists()


@pytest.mark.parametrize("override,expected", [("env=nowhere", "Available options in 'env'"),
                                               ("nonsense_key=1", "Key 'nonsense_key' is not in struct")])
def test_unknown_option_or_key_names_what_is_allowed(override, expected):
    out = subprocess.run([sys.executable, "-m", "vlmrm_exp", override], capture_output=True, text=True,
                         cwd=Path(CONF_DIR).parent)
    assert out.returncode != 0 and expected in out.stderr
