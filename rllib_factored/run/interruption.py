"""A run's interruption: SIGTERM made the graceful stop Tune gives SIGINT, the signal remembered for the exit status
(128 + its number) and for telling trials it stopped from trials that failed, and Tune's own words about it
dropped, as the command says it once in its own."""

from __future__ import annotations

import logging
import os
import signal
import socket
import sys
import threading

from rllib_factored.core import upstream

#: What Tune logs about an interruption, which the command says once in its own words (the ``--resume`` hint, the
#: trials that did not finish): its "Stop signal received", "Resume experiment with: Tuner.restore(...)", and a
#: "Failed to fetch metrics" for each trial that had not started yet, once per reading of the results.
TUNE_CHATTER = {"ray.tune.tune": ("Stop signal received", "Experiment has been interrupted"),
                "ray.tune.analysis.experiment_analysis": ("Failed to fetch metrics",)}


def _drop_tune_chatter(record: logging.LogRecord) -> bool:
    return not str(record.msg).startswith(TUNE_CHATTER.get(record.name, ()))


class Interruption:
    """While entered, SIGTERM does what SIGINT does: inside Tune's run, its graceful stop (the experiment state
    saved, the trials stopped); elsewhere, or a second time, a KeyboardInterrupt. It remembers the signal, for
    the exit status (128 + its number) and for telling trials it stopped from trials that failed.

    A SIGTERM sent to the whole process group (``timeout``, SLURM) ends Ray's own processes with the driver's, and
    Tune's graceful stop then waits on them forever: where the stop has not ended ``grace_s`` seconds after the
    signal (Docker's own grace is 10 s), the command says so and exits 143 itself. Tune saves its state first
    thing, and ``--resume`` goes on from each trial's newest whole checkpoint either way."""

    def __init__(self, grace_s: float = 5.0):
        self.signal: int | None = None
        self.grace_s = grace_s
        self._previous = None

    def __enter__(self):
        self._previous = signal.signal(signal.SIGTERM, self._on_sigterm)
        # every signal this process receives, whoever handles it (Tune handles SIGINT itself), is written here
        self._read, self._write = socket.socketpair()
        self._read.setblocking(False), self._write.setblocking(False)
        self._wakeup = signal.set_wakeup_fd(self._write.fileno(), warn_on_full_buffer=False)
        for name in TUNE_CHATTER:
            logging.getLogger(name).addFilter(_drop_tune_chatter)
        return self

    def __exit__(self, *exc):
        self.poll()
        signal.set_wakeup_fd(self._wakeup)
        self._read.close(), self._write.close()
        signal.signal(signal.SIGTERM, self._previous)
        for name in TUNE_CHATTER:
            logging.getLogger(name).removeFilter(_drop_tune_chatter)

    def _on_sigterm(self, signum, frame):
        if self.signal is None:
            watchdog = threading.Timer(self.grace_s, self._give_up)
            watchdog.daemon = True
            watchdog.start()
        self.signal = signal.SIGTERM
        handler = signal.getsignal(signal.SIGINT)  # Tune's during its run, restored by it after the first signal
        if callable(handler) and handler is not signal.default_int_handler:
            handler(signal.SIGINT, frame)
        else:
            raise KeyboardInterrupt

    def poll(self) -> int | None:
        """The signal that stopped the run, if one came: SIGTERM (handled here) or SIGINT (handled by Tune)."""
        try:
            received = self._read.recv(4096)
        except (BlockingIOError, OSError):
            received = b""
        if self.signal is None and signal.SIGINT in received:
            self.signal = signal.SIGINT
        return self.signal

    def _give_up(self) -> None:
        print(f"rllib: interrupted by SIGTERM: Ray's processes did not answer within {self.grace_s:g} s (the signal "
              f"reached them too); go on with the same command and --resume", file=sys.stderr, flush=True)
        upstream.kill_local_ray_processes()
        os._exit(self.exit_status())

    def by(self) -> str:
        return f" by {signal.Signals(self.signal).name}" if self.signal else ""

    def exit_status(self) -> int:
        return 128 + int(self.signal or signal.SIGINT)
