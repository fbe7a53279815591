#!/usr/bin/python3
"""Two builds of `ige` on the same benches, alternated, to say whether a change moved the speed.

    scripts/bench_ab.py --old /path/to/old/ige --new build/ige [--rounds 3]

Benches (each a short `ige bench` run, one JSON row): DeepSea stepping (1024 envs, 1 thread,
engine env-steps/s, 1e5 steps per env), training (DeepSea paper 8, rl, 1024 envs, 1 thread, env-steps/s) and ROMAN
decisions/s (case 7, 16 envs, 1 thread, the kinematic arm). The two builds run in turn, round after
round, so load that comes and goes hits both; prints each bench's median of new / old over the
rounds and the spread of the per-round ratios.
"""
import argparse
import json
import statistics
import subprocess

BENCHES = [
    ("deepsea steps/s", ["bench", "deepsea", "--envs", "1024", "--threads", "1", "--steps",
                         "100000", "--repeats", "1", "--json"], "env_steps_per_s"),
    ("train env-steps/s", ["bench", "train", "--scene", "deepsea", "--envs", "1024", "--threads",
                           "1", "--env-steps", "300000", "--json"], "env_steps_per_s"),
    ("roman decisions/s", ["bench", "roman", "--envs", "16", "--threads", "1", "--decisions", "5",
                           "--arm", "kinematic", "--json"], "decisions_per_s"),
]


def measure(ige, args, key):
    out = subprocess.run([ige, *args], check=True, capture_output=True, text=True).stdout
    rows = [json.loads(line) for line in out.splitlines() if line.startswith("{")]
    values = [r[key] for r in rows if key in r]
    if not values:
        raise SystemExit(f"{' '.join(args)}: no '{key}' in its JSON rows")
    return values[0]


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--old", required=True)
    p.add_argument("--new", required=True)
    p.add_argument("--rounds", type=int, default=3)
    a = p.parse_args()
    for name, args, key in BENCHES:
        ratios, olds, news = [], [], []
        for _ in range(a.rounds):
            o = measure(a.old, args, key)
            n = measure(a.new, args, key)
            olds.append(o), news.append(n), ratios.append(n / o)
        print(json.dumps({"bench": name, "old_median": statistics.median(olds),
                          "new_median": statistics.median(news),
                          "ratio_median": round(statistics.median(ratios), 3),
                          "ratio_min": round(min(ratios), 3), "ratio_max": round(max(ratios), 3),
                          "rounds": a.rounds}), flush=True)


if __name__ == "__main__":
    main()
