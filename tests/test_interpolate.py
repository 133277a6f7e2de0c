"""scoring.fill=interpolate: the held steps between two queries get the line between the two scores,
in an on-policy rollout before it trains (learn/callbacks.py: InterpolatedRewards), in an off-policy
learner's transitions before they enter its replay buffer (learn/held_back.py)."""

from __future__ import annotations

import numpy as np
import pytest

from tests.conftest import compose
from vlmrm_exp.config import ConfigError, validate
from vlmrm_exp.rewards.base import Capabilities, RewardModel
from vlmrm_exp.wrappers import RewardModelVecEnv

K = 4


class StepSquare(RewardModel):
    """The episode step squared: not a line, so an interpolated step differs from its true score,
    and the slope between queries p and q is (q^2 - p^2) / (q - p) = p + q, exact in float32."""

    @classmethod
    def declare(cls, kwargs):
        return Capabilities(frames=False, context=True, history=False, pure=True, env_reward=False)

    def __init__(self, setup=None, name: str = ""):
        super().__init__(name)

    def score(self, batch):
        return np.array([c["episode_step"] ** 2 for c in batch.contexts], dtype=np.float32)


class ScaledStepSquare(StepSquare):
    """(env index + 1) x the episode step squared: each env's slopes differ, so a correction
    applied to the wrong env shows."""

    def score(self, batch):
        return np.array(
            [(c["env_index"] + 1) * c["episode_step"] ** 2 for c in batch.contexts], dtype=np.float32
        )


def interpolated(steps: list[int], queried: list[bool], first: int, end: int) -> list[float]:
    """What one env's rewards over vector steps [first, end) must be, from its episode steps and
    which were queried: a queried step its score; another the line between the queries around it
    when the next one falls before ``end``, else the previous query's score (held)."""
    out = []
    for t in range(first, end):
        p = max(u for u in range(t + 1) if queried[u])  # an episode's first step is always queried
        later = [u for u in range(t, end) if queried[u]]
        s_p = steps[p] ** 2
        if t == p or not later:
            out.append(float(steps[t] ** 2 if t == p else s_p))
        else:
            q = later[0]
            out.append(float(s_p + (t - p) * (steps[q] ** 2 - s_p) / (q - p)))
    return out


def recorded_steps(monkeypatch) -> tuple[list, list]:
    """Per vector step of the run that follows: each env's episode step and whether it was queried."""
    steps, queried = [], []
    step_wait = RewardModelVecEnv.step_wait

    def recording_step(self):
        out = step_wait(self)
        steps.append([i["rm_context"]["episode_step"] for i in out[3]])
        queried.append([i["rm_queried"] for i in out[3]])
        return out

    monkeypatch.setattr(RewardModelVecEnv, "step_wait", recording_step)
    return steps, queried


def test_the_wrapper_lists_the_corrections_onto_the_line_between_queries():
    """FetchReach, one env, 56 steps: episode steps 0..49 then 0..5; queries at 0, 4, ..., 48, the
    terminal 49, then 0 and 4. Held rewards plus the corrections give the interpolation, exactly."""
    from vlmrm_exp.render import make_vec_env

    cfg = compose(["env=fetch_reach", "n_envs=1"])
    venv = RewardModelVecEnv(
        make_vec_env(cfg, need_frames=False), StepSquare(), every_k=K, fill="interpolate"
    )
    venv.reset()
    held, steps = [], []
    for _ in range(56):
        _, rewards, dones, infos = venv.step(np.zeros((1, 4)))
        held.append(float(rewards[0]))
        steps.append(infos[0]["rm_context"]["episode_step"])
    venv.close()
    assert steps == list(range(50)) + list(range(6))
    queried = [s % K == 0 or s == 49 for s in steps]
    assert held == [float(steps[max(u for u in range(t + 1) if queried[u])] ** 2) for t in range(56)]
    corrected = list(held)
    for t, env, delta in venv.corrections:
        assert env == 0
        corrected[t] += delta
    assert corrected == interpolated(steps, queried, 0, 56)
    assert corrected[45:50] == [44**2 + 1 * 92, 44**2 + 2 * 92, 44**2 + 3 * 92, 48**2, 48**2 + 97]


def test_an_a2c_rollout_trains_on_interpolated_rewards_and_advantages_computed_from_them(
    tmp_path, monkeypatch
):
    """Every rollout of a real A2C run: its buffer's rewards are the interpolation of the episode
    steps the envs were at (steps after its last query held), and its advantages are GAE over those
    rewards, computed here by hand."""
    from vlmrm_exp.learn.callbacks import InterpolatedRewards
    from vlmrm_exp.run import run

    steps, queried = recorded_steps(monkeypatch)
    rollouts = []
    rollout_end = InterpolatedRewards._on_rollout_end

    def recording_end(self):
        rollout_end(self)
        b = self.model.rollout_buffer
        rollouts.append(
            {
                "start": self._start,
                "rewards": b.rewards.copy(),
                "values": b.values.copy(),
                "starts": b.episode_starts.copy(),
                "advantages": b.advantages.copy(),
                "last_values": self.locals["values"].cpu().numpy().reshape(-1),
                "dones": np.asarray(self.locals["dones"], np.float32),
                "gamma": self.model.gamma,
                "lam": self.model.gae_lambda,
            }
        )

    monkeypatch.setattr(InterpolatedRewards, "_on_rollout_end", recording_end)
    cfg = compose(
        [
            "env=cartpole",
            "algo=a2c",
            "rm=ground_truth",
            "rm._target_=tests.test_interpolate.StepSquare",
            f"scoring.every_k={K}",
            "scoring.fill=interpolate",
            "+algo.kwargs.n_steps=16",
            "total_timesteps=320",
            "eval.n_episodes=0",
        ]
    )
    validate(cfg)
    run(cfg, tmp_path)
    assert len(rollouts) == 10
    steps, queried = np.array(steps), np.array(queried)
    assert queried.sum() < queried.size * 0.5  # most steps held: the test is about them
    changed = 0
    for r in rollouts:
        first, end = r["start"], r["start"] + 16
        for env in range(2):
            expected = interpolated(steps[:, env].tolist(), queried[:, env].tolist(), first, end)
            assert r["rewards"][:, env].tolist() == expected
            held = [
                float(steps[max(u for u in range(t + 1) if queried[u, env]), env] ** 2)
                for t in range(first, end)
            ]
            changed += sum(e != h for e, h in zip(expected, held))
        adv, last = np.zeros_like(r["rewards"]), np.zeros(2, np.float32)
        for t in reversed(range(16)):
            next_ok = 1.0 - (r["dones"] if t == 15 else r["starts"][t + 1])
            next_v = r["last_values"] if t == 15 else r["values"][t + 1]
            delta = r["rewards"][t] + r["gamma"] * next_v * next_ok - r["values"][t]
            last = delta + r["gamma"] * r["lam"] * next_ok * last
            adv[t] = last
        np.testing.assert_allclose(r["advantages"], adv, rtol=1e-5, atol=1e-4)
    assert changed > 50  # interpolation moved many rewards off their held value


@pytest.mark.parametrize(
    ("env", "buffer"),
    [
        (["env=pendulum", "+env.make_kwargs.max_episode_steps=30"], "HeldBackReplayBuffer"),
        pytest.param(["env=fetch_reach"], "HeldBackDictReplayBuffer", marks=pytest.mark.slow),
    ],
    ids=["pendulum", "fetch_reach"],
)
def test_sac_stores_every_transition_with_its_interpolated_reward(tmp_path, monkeypatch, env, buffer):
    """A real SAC run: every transition in its replay buffer carries the line between the queries
    around it (the next query always known by then), in the order the steps were taken, each env
    its own (the envs' slopes differ), and the last every_k - 1 steps still wait in the queue.
    Episodes end on a query one step after the one before it: Pendulum (Box observations) at step
    29 after 28, FetchReach (dict observations) at 49 after 48."""
    from vlmrm_exp.learn.callbacks import InterpolatedTransitions
    from vlmrm_exp.run import run

    steps, queried = recorded_steps(monkeypatch)
    models = []
    on_step = InterpolatedTransitions._on_step

    def recording_on_step(self):
        models[:] = [self.model]
        return on_step(self)

    monkeypatch.setattr(InterpolatedTransitions, "_on_step", recording_on_step)
    n = 120  # vector steps of 2 envs
    cfg = compose(
        [
            *env,
            "algo=sac",
            "rm=ground_truth",
            "rm._target_=tests.test_interpolate.ScaledStepSquare",
            f"scoring.every_k={K}",
            "scoring.fill=interpolate",
            f"total_timesteps={2 * n}",
            f"++env.algo_kwargs.sac.learning_starts={n}",
            "eval.n_episodes=0",
        ]
    )
    validate(cfg)
    run(cfg, tmp_path)
    replay = models[0].replay_buffer
    assert type(replay).__name__ == buffer
    steps, queried = np.array(steps), np.array(queried)
    assert len(steps) == n and queried.sum() < queried.size * 0.5
    assert (steps[:, 0] == 29).any() or (steps[:, 0] == 49).any()  # an episode ended in the run
    stored = n - (K - 1)
    assert replay.pos == stored and len(replay.queue) == K - 1 and replay.added == n
    changed = 0
    for i in range(2):
        line = interpolated(steps[:, i].tolist(), queried[:, i].tolist(), 0, n)[:stored]
        expected = [(i + 1) * r for r in line]
        assert replay.rewards[:stored, i].tolist() == expected
        first = [max(u for u in range(t + 1) if queried[u, i]) for t in range(stored)]
        held = [(i + 1) * float(steps[u, i] ** 2) for u in first]
        changed += sum(e != h for e, h in zip(expected, held))
    assert changed > 50 and replay.corrected >= changed


def test_interpolate_off_policy_is_refused_where_it_cannot_work_in_one_line():
    """HER relabels goals through the env's own reward, which every_k > 1 is not; a learner that
    starts training before the first held-back transition is stored would sample an empty buffer."""
    with pytest.raises(ConfigError) as refused:
        validate(
            compose(
                ["env=pendulum", "algo=sac", "n_envs=64", "scoring.every_k=4", "scoring.fill=interpolate"]
            )
        )
    assert str(refused.value) == (
        "scoring.fill=interpolate with scoring.every_k=4: 192 transitions (every_k - 1 steps of n_envs=64) "
        "wait outside the replay buffer, so algo=sac's learning_starts=100 would train on an empty one; "
        "set env.algo_kwargs.sac.learning_starts >= 192"
    )
    validate(
        compose(
            [
                "env=pendulum",
                "algo=sac",
                "n_envs=64",
                "scoring.every_k=4",
                "scoring.fill=interpolate",
                "++env.algo_kwargs.sac.learning_starts=192",
            ]
        )
    )
    with pytest.raises(ConfigError, match="^algo=ddpg_her with rm=depth_blind: HER relabels"):
        validate(
            compose(
                [
                    "env=fetch_reach",
                    "rm=depth_blind",
                    "algo=ddpg_her",
                    "scoring.every_k=4",
                    "scoring.fill=interpolate",
                ]
            )
        )
    for algo in ("sac", "ddpg", "ppo"):
        validate(
            compose(
                [
                    "env=fetch_reach",
                    "rm=depth_blind",
                    f"algo={algo}",
                    "scoring.every_k=4",
                    "scoring.fill=interpolate",
                ]
            )
        )


@pytest.mark.parametrize("algo", ["a2c", "ppo", "sac", "ddpg", "ddpg_her"])
def test_the_algo_files_on_policy_fact_is_the_classes(algo):
    from hydra.utils import get_class
    from stable_baselines3.common.on_policy_algorithm import OnPolicyAlgorithm

    node = compose([f"algo={algo}"]).algo
    assert bool(node.get("on_policy", False)) == issubclass(get_class(node._target_), OnPolicyAlgorithm)
