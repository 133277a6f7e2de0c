"""Exact resume under every stateful piece (issue 25, item 4): a run stopped by a signal at a
chosen step and resumed in the same run dir ends bitwise equal to the uninterrupted run (policy
tensors by ``torch.equal``, metrics.json, training curve, hack monitor, checkpoint meta), with
the stop placed where the piece's state is what decides the next steps.

The mutations each test kills (applied by hand, the test failed, reverted; issue 20, item 10):

- ``test_sac_stopped_in_its_random_warm_up_resumes_exactly``: the action-space RNG not restored on
  resume (``run_state.set_rng_state`` without its ``model.action_space...`` line). Before
  ``learning_starts`` SAC acts with ``action_space.sample()``; SB3's load reseeds that RNG, so a
  resume that does not put it back replays the run's first random actions.
- ``test_every_k_extrapolate_resumes_exactly[after_a_query]``: the extrapolate slope zeroed in the
  saved wrapper state (``RewardModelVecEnv.state()`` returning ``np.zeros_like(self._slope)``, or
  ``load_state`` zeroing it): the two fill steps after the stop would hold instead of
  extrapolate, and the policy trained on those rewards differs.
- ``test_every_k_extrapolate_resumes_exactly[before_a_query]``: the steps since the last query
  zeroed in the saved wrapper state (``"since"``, in ``state()`` or ``load_state``): the next
  query's slope would divide by 1 instead of 3. (The slope itself is recomputed at that query,
  so this stop cannot see a zeroed slope in the outcome; its saved-state check does.)
- ``test_frame_cache_resumes_with_its_entries``: the frame cache's entries dropped on resume
  (``CachedReward.load_own_state`` starting an empty dict): frames cached before the stop
  become misses, ``rm/cache_hits`` and ``rm/cache_misses`` differ.
- ``test_standardised_members_resume_with_their_statistics``: rm=ensemble's running member
  statistics not restored (``MemberEnsemble.load_state`` without its ``self.running.load_state``
  line): every score after the stop is standardised by fresh statistics.
"""

from __future__ import annotations

import pickle

import pytest

from tests.test_checkpoint import FAST, MONITOR, _assert_same, _outcome, _run, _saved_state

# FetchReach + SAC, 2 envs: every episode lasts 50 vectorized steps (100 timesteps); no evaluation
# episodes (they add only a function of the policy, which is compared itself).
SAC_SMALL = [
    *FAST,
    *MONITOR,
    "total_timesteps=160",
    "eval.n_episodes=0",
    "env.algo_kwargs.sac.learning_starts=120",
    "task.curve_every=50",
    "task.checkpoint.every=0",
]
EVERY_K = [*SAC_SMALL, "scoring.every_k=3", "scoring.fill=extrapolate"]
# A2C's rollouts are 5 steps of each env; MiniGrid-Empty-5x5 episodes end at the goal or step 100.
CACHED = [
    "env=minigrid",
    "algo=a2c",
    "rm=clip_tiny",
    "scoring.cache_size=8",
    "n_envs=2",
    "total_timesteps=200",
    "eval.n_episodes=0",
    "task.curve_every=50",
    "task.checkpoint.every=0",
    *MONITOR,
    "task.progress_bar=false",
    "task.video.n_episodes=0",
    "verbose=false",
]


@pytest.fixture(scope="module")
def straight(tmp_path_factory):
    """The uninterrupted run of a config, run once per module and config."""
    done: dict[tuple, dict] = {}

    def outcome(overrides: list[str], algo: str) -> dict:
        if tuple(overrides) not in done:
            run_dir = tmp_path_factory.mktemp("straight")
            _run(overrides, run_dir)
            done[tuple(overrides)] = _outcome(run_dir, algo)
        return done[tuple(overrides)]

    return outcome


def _stopped_and_resumed(overrides: list[str], run_dir, monkeypatch, stop_at: int) -> dict:
    """Stop a run by a signal at ``stop_at``, resume it; return the state the stop saved."""
    _run(overrides, run_dir, monkeypatch, stop_at)
    stopped = _saved_state(run_dir)
    assert not (run_dir / "metrics.json").exists()
    _run(overrides, run_dir)
    return stopped


def test_sac_stopped_in_its_random_warm_up_resumes_exactly(tmp_path, monkeypatch, straight):
    stopped = _stopped_and_resumed(SAC_SMALL, tmp_path, monkeypatch, stop_at=60)
    assert stopped["reward_env"]["steps"] == 60 < 120  # in the warm-up: actions from the action space
    expected = straight(SAC_SMALL, "SAC")
    assert expected["meta"]["n_updates"] == (160 - 120) // 2  # trained on the warm-up's transitions
    _assert_same(_outcome(tmp_path, "SAC"), expected)


@pytest.mark.parametrize(
    ("stop_at", "since"),
    [
        # vectorized step t ends at 2 (t + 1) timesteps and is episode step t % 50; every_k=3
        # queries episode steps 0, 3, ..., 48 and 49 (the terminal one).
        pytest.param(68, 0, id="after_a_query"),  # t = 33 queried; 34, 35 extrapolate
        pytest.param(72, 2, id="before_a_query"),  # t = 35 extrapolated; 36 queries
    ],
)
def test_every_k_extrapolate_resumes_exactly(tmp_path, monkeypatch, straight, stop_at, since):
    saved = _stopped_and_resumed(EVERY_K, tmp_path, monkeypatch, stop_at)["reward_env"]
    expected = straight(EVERY_K, "SAC")
    _assert_same(_outcome(tmp_path, "SAC"), expected)
    assert saved["steps"] == stop_at and saved["since"].tolist() == [since, since]
    assert (saved["slope"] != 0).all()  # a slope the fill steps after the stop would use
    # per env: 18 queries in the first 50-step episode, then episode steps 0, 3, ..., 27
    assert expected["metrics"]["rm_calls"] == 2 * (18 + 10)


def test_frame_cache_resumes_with_its_entries(tmp_path, monkeypatch, straight):
    """MiniGrid's frames repeat (every episode starts from the same state), so a small cache
    hits, and is full (evicting) at the stop."""
    stopped = _stopped_and_resumed(CACHED, tmp_path, monkeypatch, stop_at=108)
    expected = straight(CACHED, "A2C")
    _assert_same(_outcome(tmp_path, "A2C"), expected)
    # the stop went back to its rollout's start (100), with a full cache that had hit
    assert stopped["reward_env"]["steps"] == 100
    entries = pickle.loads(stopped["reward_model"]["state"])["own"]["rewards"]
    assert len(entries) == 8 and stopped["reward_model"]["stats"]["cache_hits"] > 0
    cache = {k: v for k, v in expected["metrics"].items() if k.startswith("rm/cache_")}
    assert cache.keys() == {"rm/cache_hits", "rm/cache_misses", "rm/cache_hit_rate"}
    # every training step scored once, each frame either from the cache or from the model
    assert cache["rm/cache_hits"] + cache["rm/cache_misses"] == 200
    assert cache["rm/cache_hit_rate"] == cache["rm/cache_hits"] / 200
    assert cache["rm/cache_hits"] > stopped["reward_model"]["stats"]["cache_hits"]  # hits after the stop too


INTERPOLATED = [
    *[o for o in CACHED if not o.startswith(("env=", "rm=", "scoring."))],
    "env=fetch_reach",
    "rm=depth_blind",
    "scoring.every_k=3",
    "scoring.fill=interpolate",
]


def test_interpolated_rollouts_resume_exactly(tmp_path, monkeypatch, straight):
    """A2C under scoring.fill=interpolate, stopped inside a rollout: the run goes back to the
    rollout's start, where no correction is pending, and trains on the same corrected rewards."""
    stopped = _stopped_and_resumed(INTERPOLATED, tmp_path, monkeypatch, stop_at=108)
    assert stopped["reward_env"]["steps"] == 100 and stopped["reward_env"]["corrections"] == []
    assert stopped["callbacks"]["interpolate"]["applied"] > 0
    _assert_same(_outcome(tmp_path, "A2C"), straight(INTERPOLATED, "A2C"))


INTERPOLATED_SAC = [*SAC_SMALL, "scoring.every_k=4", "scoring.fill=interpolate"]


@pytest.mark.slow  # ~8 s: make test's 5-minute budget
def test_held_back_transitions_resume_exactly(tmp_path, monkeypatch, straight):
    """SAC under scoring.fill=interpolate, stopped at vector step 34 (queried at 32): steps 31-33
    wait outside the replay buffer, 31 corrected, 33 not yet. The queue is part of the buffer the
    checkpoint pickles, so the resumed run stores and trains on the same rewards."""
    stopped = _stopped_and_resumed(INTERPOLATED_SAC, tmp_path, monkeypatch, stop_at=68)
    assert stopped["reward_env"]["steps"] == 68 and stopped["reward_env"]["corrections"] == []
    _assert_same(_outcome(tmp_path, "SAC"), straight(INTERPOLATED_SAC, "SAC"))


# rm=ensemble: two members of the same model on different scales (the front view's pixels and ten
# times the side view's), standardised by their running statistics before they combine.
MEMBERS = [
    *SAC_SMALL,
    "rm=ensemble",
    "rm.members=[depth_blind,{rm:depth_blind,view:'${env.views.side}',scale:10}]",
    "scoring.standardize=true",
]


def test_standardised_members_resume_with_their_statistics(tmp_path, monkeypatch, straight):
    """Stopped in SAC's warm-up, whose rewards fill the replay buffer the updates after 120 learn
    from: a resume that restarted the members' running means and stds would standardise every
    later score differently."""
    stopped = _stopped_and_resumed(MEMBERS, tmp_path, monkeypatch, stop_at=60)
    expected = straight(MEMBERS, "SAC")
    _assert_same(_outcome(tmp_path, "SAC"), expected)
    running = pickle.loads(stopped["reward_model"]["state"])["running"]
    assert running["n"] == 60  # every state scored before the stop, in the statistics
