"""Ours against the hand-written Opti in CPU time (``process_time``), interleaved in one process: one
``CompiledProblem(problem).solve()``, Opti + IPOPT, and ``spacetime.solve(problem)`` (the default strategy),
medians over the rounds, ratios to Opti. Less noisy than compare.py's wall clock on a shared machine.

    python benchmarks/cpu_compare.py ROUNDS cartpole:26 cartpole:51 acrobot:26
"""

import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import compare  # noqa: E402
import peers  # noqa: E402


def main() -> None:
    rounds = int(sys.argv[1])
    for arg in sys.argv[2:]:
        ex, n = arg.split(":")
        s = peers.spec_of(ex, int(n))
        chans = compare.channel_order(s)  # (else solve()'s CPU time would include this transcription)
        run = {"ours": lambda: compare.ours_run(s), "opti": lambda: peers.opti_run(s),
               "solve()": lambda: compare.ours_default_run(s, chans)}
        for f in run.values():  # warm-up
            f()
        T = {k: [] for k in run}
        B = {k: [] for k in run}
        C = {}
        for _ in range(rounds):
            for k, f in run.items():
                t = time.process_time()
                r = f()
                T[k].append(time.process_time() - t)
                B[k].append(r["build_s"])
                C[k] = r["cost"]
        med = {k: float(np.median(v)) * 1e3 for k, v in T.items()}
        print(f"{ex} {n}: CPU ms ours {med['ours']:.1f} (build {np.median(B['ours']) * 1e3:.1f}) opti {med['opti']:.1f} "
              f"solve() {med['solve()']:.1f} (build {np.median(B['solve()']) * 1e3:.1f}) | ours/opti "
              f"{med['ours'] / med['opti']:.3f} solve()/opti {med['solve()'] / med['opti']:.3f} | cost "
              f"{C['ours']:.10g} {C['opti']:.10g} {C['solve()']:.10g}", flush=True)


if __name__ == "__main__":
    main()
