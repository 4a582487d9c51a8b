"""Time per step from Python against the same steps inside `lumped replay`.

    python step_overhead.py [SEQUENCE.jsonl] [--rounds R]

For N = 1 and N = 1000 (Lumped Error + Observable Joints, seed 1): each
round replays the sequence once through Tracker.step from Python (a wall
clock around each call, frames prepared beforehand as a live loop has
them) and once through lumped.replay (the CLI's loop, which times the step
inside Rust). The two runs compute the same steps bit for bit, so frame i's
difference is the binding's overhead for that call: converting the arrays,
releasing the GIL, the diagnostics object. Rounds alternate the two; the
figures are medians over frames 1-139 and rounds, with the spread of the
per-round medians.
"""

import argparse
import pathlib
import statistics
import time

import numpy as np

import lumped

HERE = pathlib.Path(__file__).resolve()
DEFAULT = HERE.parents[2] / "data" / "sequences" / "psm_stationary_seed1.jsonl"


def python_steps(seq, frames, n):
    t = lumped.Tracker(seq.header, mode="lumped-joints", particles=n, seed=1)
    us = []
    for f in frames:
        start = time.perf_counter()
        t.step(**f)
        us.append(1e6 * (time.perf_counter() - start))
    return np.array(us)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("sequence", nargs="?", default=str(DEFAULT))
    ap.add_argument("--rounds", type=int, default=5)
    args = ap.parse_args()
    seq = lumped.read_sequence(args.sequence)
    frames = [seq.frame(i) for i in range(len(seq))]
    print(f"{pathlib.Path(args.sequence).name}, {len(seq)} frames, lumped-joints, {args.rounds} rounds")
    print(f"{'N':>5} {'from Python (us)':>17} {'in replay (us)':>15} {'overhead/call (us)':>19} {'ratio':>6}")
    for n in (1, 1000):
        py, rs, over = [], [], []
        for _ in range(args.rounds):
            p = python_steps(seq, frames, n)[1:]
            r = lumped.replay(seq, mode="lumped-joints", particles=n, seed=1).step_us[1:]
            py.append(np.median(p))
            rs.append(np.median(r))
            over.append(np.median(p - r))
        spread = lambda v: f"{statistics.median(v):8.1f} [{min(v):.1f}-{max(v):.1f}]"
        print(f"{n:>5} {spread(py):>17} {spread(rs):>15} {spread(over):>19} {statistics.median(py) / statistics.median(rs):6.3f}")


if __name__ == "__main__":
    main()
