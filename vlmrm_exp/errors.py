"""How a run ends early: the errors every stage may raise and the exit status of each, in one
place; nothing here imports the rest of the package.

Exit codes: a config mistake -> 2, found before any heavy work; the reward model unavailable
at start (weights or server missing: nothing was trained) -> 3; the reward model lost mid-run,
after its server's restarts or wait (a checkpoint was saved, a rerun resumes; under SLURM the
job has requeued itself, vlmrm_exp/learn/requeue.py) -> 75, EX_TEMPFAIL of sysexits.h, "try
again later"; a corrupt checkpoint -> 2; a pre-emption signal -> 128 + the signal number (SIGTERM 143,
SIGUSR1 138), after the checkpoint was written and submitit's own handler had its chance to
requeue.
"""

from __future__ import annotations

from collections.abc import Callable

EXIT_CONFIG = 2
EXIT_RM_UNAVAILABLE = 3
EXIT_RM_LOST = 75
EXIT_CORRUPT_CHECKPOINT = 2
EXIT_SIGNAL_BASE = 128  # + the signal number, as a shell reports a process killed by it


def signal_exit_code(signum: int) -> int:
    return EXIT_SIGNAL_BASE + int(signum)


class ConfigError(ValueError):
    """A config mistake, reported as one line (exit 2) before any heavy work."""


class RunInterrupted(SystemExit):
    """The run stopped early with a checkpoint saved (or refused to start); ``code`` is the exit
    status, ``message`` the one line it leaves on stderr."""

    def __init__(self, code: int, message: str, forward: Callable[[], None] | None = None):
        super().__init__(code)
        self.message = message
        self._forward = forward  # hands a pre-emption signal on (SignalCatcher.forward), if one stopped it

    def forward_signal(self) -> None:
        """Hand the signal to the handler installed before ours (submitit requeues and exits there)."""
        if self._forward is not None:
            self._forward()


# The pre-emption signal catchers in effect (learn/signals.py's SignalCatcher, one per training
# run), here so that code below the learner can ask whether a stop is pending.
SIGNAL_CATCHERS: list = []


def stop_pending() -> bool:
    """A pre-emption signal arrived and the run has not acted on it yet. Long waits inside a step
    (a lost vLLM server waited for or restarted) give up on it, so that the checkpoint is written
    before SLURM's kill follows its signal."""
    return any(c.received is not None for c in SIGNAL_CATCHERS)
