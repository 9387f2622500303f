"""What ``spacetime solve`` shows while it works (a live display or plain lines) and how it takes Ctrl-C."""

from __future__ import annotations

import sys

from .common import err


HEARTBEAT_S = 10.0  # without a terminal, a progress line at least this often


class _Progress:
    """What ``solve`` shows while it works, and its Ctrl-C.

    On a terminal: a rich Live display (the stage being solved, the current iteration). Otherwise (piped,
    CI, nohup): plain lines on stderr, one per solve of the strategy (its grid, basis and solver) and one
    at least every ``heartbeat`` seconds. Ctrl-C before the first iteration, or a second Ctrl-C, raises
    KeyboardInterrupt (nothing to keep); a first one after it makes the next iteration tell the solver to
    stop (``False``), and the strategy returns its best iterate so far.
    """

    def __init__(self, head: str, mode: str, heartbeat: float = HEARTBEAT_S, stream=None):
        import threading
        import time

        self.head, self.mode, self.heartbeat = head, mode, heartbeat  # mode: live, lines or quiet
        self.stream = stream if stream is not None else sys.stderr
        self.clock = time.monotonic
        self.t0 = self.last_line = self.clock()
        self.stage = "setting up"
        self.n_solves = 0
        self.iterate = None
        self.seen_iterate = False
        self.interrupted = False
        self.live = None
        self._lock = threading.Lock()
        self._done = threading.Event()
        self._thread = None

    # the solver's hooks
    def __call__(self, it):
        self.iterate, self.seen_iterate = it, True
        if self.interrupted:
            return False
        if self.live is not None:
            from rich.text import Text

            self.live.update(Text(f"{self.head}\n  {self.stage}\n  iteration {it.iteration:4d}   objective "
                                  f"{it.objective: .6e}   violation {it.violation:.2e}"))
        return None

    def on_solve(self, cp) -> None:
        self.n_solves += 1
        self.iterate = None
        self.stage = f"solve {self.n_solves}: {_stage_text(cp)}"
        if self.live is not None:
            from rich.text import Text

            self.live.update(Text(f"{self.head}\n  {self.stage}"))
        elif self.mode == "lines":
            self._line(f"  {self.stage}")

    # the display
    def _line(self, text: str) -> None:
        with self._lock:
            self.stream.write(text + "\n")
            self.stream.flush()
            self.last_line = self.clock()

    def _beat(self) -> None:
        while not self._done.wait(min(1.0, self.heartbeat)):
            if self.clock() - self.last_line >= self.heartbeat:
                it = self.iterate
                now = (f"iteration {it.iteration}, objective {it.objective:.6e}, violation {it.violation:.2e}"
                       if it is not None else "preparing the solve" if self.n_solves else "setting up")
                self._line(f"  {self.clock() - self.t0:.0f} s: "
                           + (f"solve {self.n_solves}, " if self.n_solves else "") + now)

    def _sigint(self, signum, frame) -> None:
        again, self.interrupted = self.interrupted, True  # set even when the raise below is swallowed
        if again or not self.seen_iterate:  # (CasADi catches it inside a solver and returns: the next
            raise KeyboardInterrupt          # iterate then stops the strategy)
        if self.mode == "lines":
            self._line("  interrupted: stopping at the next iteration, keeping the best iterate so far "
                       "(Ctrl-C again: stop now, write nothing)")
        elif self.live is not None:
            self.live.console.print("interrupted: stopping at the next iteration, keeping the best iterate so far "
                                    "(Ctrl-C again: stop now, write nothing)", highlight=False, markup=False)

    def __enter__(self):
        import signal
        import threading

        try:
            self._old_sigint = signal.signal(signal.SIGINT, self._sigint)
        except ValueError:  # not the main thread: Ctrl-C stays Python's
            self._old_sigint = None
        if self.mode == "live":
            from rich.live import Live
            from rich.text import Text

            self.live = Live(Text(self.head), console=err, refresh_per_second=12, transient=False)
            self.live.__enter__()
        elif self.mode == "lines":
            self._line(self.head)
            self._thread = threading.Thread(target=self._beat, daemon=True)
            self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        import signal

        self._done.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)  # its last line before ours
        if self.live is not None:
            self.live.__exit__(*exc)
            self.live = None
        elif self.mode == "lines" and exc[0] is None:
            it = self.iterate
            self._line(f"  {'stopped' if self.interrupted else 'done'} after {self.clock() - self.t0:.1f} s"
                       + ("" if it is None else
                       f" (last iteration {it.iteration}, violation {it.violation:.2e})"))
        if self._old_sigint is not None:
            signal.signal(signal.SIGINT, self._old_sigint)


def _stage_text(cp) -> str:
    """One solve of a strategy: its grid, basis, size and how it is solved (the KKT path only when this
    problem takes it)."""
    p = cp.problem
    basis = p.basis.type + ("" if p.force_basis.type == p.basis.type else f", forces {p.force_basis.type}")
    if getattr(cp, "direct", None) is not None:
        how = f"one KKT solve (an equality-constrained QP), else {cp.options.name}"
    elif getattr(cp, "fatrop", None) is not None:
        how = "fatrop"
    else:
        how = cp.options.name
    return f"{cp.tr.n} samples, {basis} basis, {cp.tr.nw} unknowns: {how} (set up in {cp.build_s:.2f} s)"

