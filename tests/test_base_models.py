"""Exact tests of the base models the composition oracle (test_compositions.py) takes its base
scores from: depth_blind against a pinhole projection computed here, from the camera's azimuth,
elevation, distance, lookat and fovy (closed form, and through MuJoCo's own free camera), and the
scripted test VLM's answers and the VLM parse path on scripted answers, each reward written out.
CLIP is checked against its formula in test_clip.py."""

from __future__ import annotations

import math
import re

import mujoco
import numpy as np
import pytest

from tests.conftest import compose
from vlmrm_exp.rewards import RewardBatch, build_reward_model
from vlmrm_exp.rewards.depth_blind import DepthBlindReward
from vlmrm_exp.rewards.setup import reward_setup
from vlmrm_exp.rewards.vlm.backend import BACKENDS, VLMAnswer
from vlmrm_exp.testing.scripted_vlm import ScriptedVLMBackend, answer_text, spellings

LOOKAT = (1.3, 0.75, 0.55)


def _score(model, contexts: list[dict]) -> list[float]:
    return model.score(RewardBatch(None, contexts, np.zeros(len(contexts)))).tolist()


def _context(camera: dict, gripper, target, image_size, fovy: float) -> dict:
    return {
        "camera": camera,
        "gripper": list(gripper),
        "target": list(target),
        "image_size": list(image_size),
        "fovy": fovy,
    }


# ---- depth_blind


def test_depth_blind_on_a_level_camera_is_the_closed_form_pixel_distance():
    """Azimuth 180, elevation 0, distance 2: the camera sits 2 m along +x from the lookat, looks
    along -x, its image's right is +y and its up +z. A point lookat + (0, dy, dz) lies 2 m deep
    and lands at (W/2 + f dy / 2, H/2 - f dz / 2), f = (H/2) / tan(fovy/2)."""
    camera = {"azimuth": 180.0, "elevation": 0.0, "distance": 2.0, "lookat": list(LOOKAT)}
    h, w, fovy = 120, 160, 45.0
    f = (h / 2) / math.tan(math.radians(fovy / 2))
    lookat = np.array(LOOKAT)
    gripper, target = lookat + (0.0, 0.1, 0.05), lookat + (0.0, -0.05, 0.0)
    # (u, v): gripper (80 + 0.05 f, 60 - 0.025 f), target (80 - 0.025 f, 60)
    expected = -math.hypot(0.075 * f, 0.025 * f)
    ctx = _context(camera, gripper, target, (h, w), fovy)
    assert _score(DepthBlindReward(), [ctx]) == pytest.approx([expected], rel=1e-6)
    assert _score(DepthBlindReward(scale=0.5), [ctx]) == pytest.approx([expected / 2], rel=1e-6)
    # 0.3 m nearer the camera, the same offsets: no depth in the pixel distance, only perspective
    nearer = _context(camera, gripper + (0.3, 0, 0), target + (0.3, 0, 0), (h, w), fovy)
    assert _score(DepthBlindReward(), [nearer]) == pytest.approx([expected * 2 / 1.7], rel=1e-6)


def _mujoco_projection(camera: dict, points: np.ndarray, image_size, fovy: float) -> np.ndarray:
    """Pixel coordinates (u right, v down) of ``points`` as MuJoCo's own free camera sees them:
    its mono eye (the average of the scene's two eye cameras) and its frustum at fovy."""
    model = mujoco.MjModel.from_xml_string(
        f'<mujoco><visual><global fovy="{fovy}"/></visual><worldbody/></mujoco>'
    )
    data = mujoco.MjData(model)
    free = mujoco.MjvCamera()
    free.type = mujoco.mjtCamera.mjCAMERA_FREE
    free.azimuth, free.elevation, free.distance = camera["azimuth"], camera["elevation"], camera["distance"]
    free.lookat[:] = camera["lookat"]
    scene = mujoco.MjvScene(model, maxgeom=1)
    mujoco.mj_forward(model, data)
    mujoco.mjv_updateScene(
        model, data, mujoco.MjvOption(), mujoco.MjvPerturb(), free, mujoco.mjtCatBit.mjCAT_ALL, scene
    )
    eye = mujoco.mjv_averageCamera(scene.camera[0], scene.camera[1])
    forward, up = np.array(eye.forward), np.array(eye.up)
    rel = points - np.array(eye.pos)
    x, y, z = rel @ np.cross(forward, up), rel @ up, rel @ forward
    h, w = image_size
    pixels_per_unit = (h / 2) / (eye.frustum_top / eye.frustum_near)  # the near plane's half height
    return np.stack([w / 2 + pixels_per_unit * x / z, h / 2 - pixels_per_unit * y / z], axis=-1)


CAMERAS = [
    {"azimuth": 132.0, "elevation": -14.0, "distance": 2.5, "lookat": list(LOOKAT)},  # study45
    {"azimuth": 90.0, "elevation": -20.0, "distance": 1.6, "lookat": list(LOOKAT)},  # side
    {"azimuth": 37.0, "elevation": -50.0, "distance": 1.2, "lookat": [1.25, 0.7, 0.6]},
]


@pytest.mark.parametrize("image_size,fovy", [((224, 224), 45.0), ((120, 160), 60.0)])
def test_depth_blind_is_minus_the_pixel_distance_in_mujocos_own_camera(image_size, fovy):
    rng = np.random.default_rng(0)
    contexts, expected = [], []
    for camera in CAMERAS:
        for _ in range(4):  # gripper and target within FetchReach's workspace
            gripper, target = rng.uniform([1.1, 0.5, 0.4], [1.5, 1.0, 0.7], size=(2, 3))
            uv = _mujoco_projection(camera, np.stack([gripper, target]), image_size, fovy)
            contexts.append(_context(camera, gripper, target, image_size, fovy))
            expected.append(-float(np.linalg.norm(uv[0] - uv[1])))
    got = _score(DepthBlindReward(), contexts)
    np.testing.assert_allclose(got, expected, rtol=1e-5)
    assert min(expected) < -10  # distances of many pixels, not a degenerate geometry


# ---- the scripted test VLM and the VLM parse path


def _hash(frame: np.ndarray) -> int:
    """pixel_hash written out: sum over the bytes of (1 + i % 997) * byte_i."""
    return sum((1 + i % 997) * int(b) for i, b in enumerate(frame.ravel().tolist()))


def _frame(*bytes_at: tuple[int, int]) -> np.ndarray:
    """A 24x24 black frame (1728 bytes: the weights wrap past 997) with the given (index, byte)s."""
    flat = np.zeros(24 * 24 * 3, dtype=np.uint8)
    for i, b in bytes_at:
        flat[i] = b
    return flat.reshape(24, 24, 3)


# byte 7 at 0 (weight 1); 200 at 1000 (weight 1 + 1000 % 997 = 4); 1 at 996 (weight 997) and 5 at
# 997 (weight 1 again); 1 at 318 (weight 319)
FRAMES = [_frame((0, 7)), _frame((1000, 200)), _frame((996, 1), (997, 5)), _frame((318, 1))]
HASHES = [7, 800, 997 + 5, 319]
CARTPOLE_REWARDS = [0.07, 0.0, 0.02, 0.19]  # "0.dd", dd = hash % 100
FETCH_REWARDS = [-8.0, -161.0, -43.0, -320.0]  # "-n", n = 1 + hash % 320


def test_the_test_frames_have_the_hashes_written_out():
    assert [_hash(f) for f in FRAMES] == HASHES


def _vlm(overrides: list[str], run_dir):
    cfg = compose(["rm=vlm_scripted", "few_shot=none", *overrides])
    return build_reward_model(cfg.rm, reward_setup(cfg, run_dir, None))


def _batch(frames, step: int) -> RewardBatch:
    ctxs = [{"env_index": i, "episode_step": step, "episode_start": step == 0} for i in range(len(frames))]
    return RewardBatch(np.stack(frames), ctxs, np.zeros(len(frames)))


@pytest.mark.parametrize("env,rewards", [("cartpole", CARTPOLE_REWARDS), ("fetch_reach", FETCH_REWARDS)])
def test_scripted_vlm_answers_the_pixel_hash_in_the_spelling_the_prompt_forces(env, rewards, tmp_path):
    model = _vlm([f"env={env}", "rm.mode=absolute"], tmp_path)
    got = model.score(_batch(FRAMES, 0))
    np.testing.assert_array_equal(got, np.float32(rewards))
    assert model.stats == {"calls": 4, "parse_failures": 0, "backend_errors": 0}


def test_scripted_vlm_relative_answers_the_sign_of_the_hash_change(tmp_path):
    """Per env: its frames over steps 0..3; step 0 has nothing to compare with (0, no call)."""
    model = _vlm(["env=cartpole", "rm.mode=relative"], tmp_path)
    a, b, c, d = FRAMES  # hashes 7, 800, 1002, 319
    per_step = [(a, d), (b, c), (b, a), (c, c)]  # (env 0, env 1) at steps 0, 1, 2, 3
    got = [model.score(_batch(frames, t)).tolist() for t, frames in enumerate(per_step)]
    # env 0: 7 -> 800 up, 800 -> 800 same, 800 -> 1002 up; env 1: 319 -> 1002 up, -> 7 down, -> 1002 up
    assert got == [[0.0, 0.0], [1.0, 1.0], [0.0, -1.0], [1.0, 1.0]]
    assert model.stats["calls"] == 6


def test_every_envs_forcing_regex_admits_a_scripted_spelling():
    """Else the parse would clip the scripted answer to one end of the scale, a constant."""
    for env in ("cartpole", "pendulum", "minigrid", "taxi", "fetch_reach"):
        regex = compose([f"env={env}", "rm=vlm_scripted"]).rm.prompt.absolute.regex
        for h in (0, 7, 99, 319, 320, 12345):
            assert any(re.fullmatch(regex, s) for s in spellings(h)), (env, regex, h)
        assert answer_text([_frame()], regex) in spellings(0)


class FixedAnswers(ScriptedVLMBackend):
    """Answers ``script`` in order (None: a failed request), whatever the frames."""

    script: list = []

    def generate(self, requests):
        out = []
        for _ in requests:
            text = self.script.pop(0)
            out.append(VLMAnswer(error="HTTP 500") if text is None else VLMAnswer(text=text))
        return out


PARSE = [
    # (answer, reward with fallback=previous, reward with fallback=0.1): CartPole's scale is [0, 1]
    ("0.37", 0.37, 0.37),
    ("Reward: 0.8, maybe 0.9", 0.8, 0.8),  # the first number
    ("garbage", 0.8, 0.1),  # unreadable: the previous reward, or the fixed fallback
    ("1.5", 1.0, 1.0),  # clipped to the scale
    ("\u22120.2", 0.0, 0.0),  # a unicode minus, clipped
    (".5", 0.5, 0.5),
    ("", 0.5, 0.1),
    ("0,25", 0.25, 0.25),  # a decimal comma
    (None, 0.25, 0.1),  # the request failed
]


@pytest.mark.parametrize("fallback,column", [("previous", 1), ("0.1", 2)])
def test_vlm_parse_path_on_scripted_answers(fallback, column, tmp_path, monkeypatch):
    monkeypatch.setitem(BACKENDS, "fixed", f"{__name__}.FixedAnswers")
    monkeypatch.setattr(FixedAnswers, "script", [row[0] for row in PARSE])
    model = _vlm(["env=cartpole", "rm.backend=fixed", f"rm.fallback={fallback}"], tmp_path)
    got = [float(model.score(_batch([FRAMES[0]], t))[0]) for t in range(len(PARSE))]
    np.testing.assert_array_equal(got, np.float32([row[column] for row in PARSE]))
    assert model.stats == {"calls": 9, "parse_failures": 2, "backend_errors": 1}


def test_vlm_parse_path_on_fetch_reachs_pixel_scale(tmp_path, monkeypatch):
    """FetchReach's scale is [-320, 0]; before any answer, fallback=previous is its worst, -320."""
    monkeypatch.setitem(BACKENDS, "fixed", f"{__name__}.FixedAnswers")
    monkeypatch.setattr(FixedAnswers, "script", ["x", "-23 pixels", "-400", "+5", "-7"])
    model = _vlm(["env=fetch_reach", "rm.backend=fixed"], tmp_path)
    got = [float(model.score(_batch([FRAMES[0]], t))[0]) for t in range(5)]
    assert got == [-320.0, -23.0, -320.0, 0.0, -7.0]
