"""What a ROMAN reset costs beside a decision, in one process (issue "nothing lost", item 4).

Since scene revision 6 every reset builds the env's Bullet world afresh (PhysicsWorlds::rebuild),
so that an episode depends on nothing before it and a resume can replay it. This times
`reset_next` (the rebuild, the case layout, the IK start, the first camera frame) and `step`
(one decision: 1 simulated second) on the same envs, and prints one JSON row with their
per-env milliseconds and `reset_per_decision` (what one reset costs in decisions; an episode of
D decisions pays reset_per_decision / D of its time for the fresh world and the rest of the
reset). Median over --rounds rounds. Target: reset_per_decision <= 0.5 (an episode of 10
decisions pays at most 5 %).

Usage: /usr/bin/python3 bench/roman_reset_bench.py [--pydir build/python] [--arm kinematic]
       [--case 7] [--envs 16] [--rounds 5]
"""
import argparse
import json
import statistics
import sys
import time


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--pydir", default="build/python")
    ap.add_argument("--arm", default="kinematic")
    ap.add_argument("--case", default="7")
    ap.add_argument("--envs", type=int, default=16)
    ap.add_argument("--rounds", type=int, default=5)
    a = ap.parse_args()
    sys.path.insert(0, a.pydir)
    import numpy as np
    import ige._ige as m

    n = a.envs
    h = m.VecEnvHandle("roman", {"arm": a.arm, "case": a.case}, n, 1)
    h.reset(list(range(n)))
    resets, decisions = [], []
    for r in range(a.rounds):
        t = time.perf_counter()
        for i in range(n):
            h.reset_next(i)
        resets.append((time.perf_counter() - t) / n)
        t = time.perf_counter()
        for k in range(4):
            h.step(np.full(n, (r + k) % 7, dtype=np.int32))
        decisions.append((time.perf_counter() - t) / (4 * n))
    reset, decision = statistics.median(resets), statistics.median(decisions)
    print(json.dumps({"arm": a.arm, "case": int(a.case), "envs": n, "threads": 1,
                      "reset_ms": round(reset * 1e3, 3), "decision_ms": round(decision * 1e3, 3),
                      "reset_per_decision": round(reset / decision, 3)}))


if __name__ == "__main__":
    main()
