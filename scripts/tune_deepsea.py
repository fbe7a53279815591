#!/usr/bin/env python3
"""DeepSea's one PPO setting for every method, chosen method-neutrally (issue 10).

Trains every method with every candidate setting on tuning seeds that the reported results do
not use (101, 102), at sizes 64 and 128, the same budget for every method, and scores a setting by
the mean over methods (each weighted equally) of the mean over sizes and seeds of the final
sampled evaluation return (`final_eval_return_sample`: the paper's curves; fractional, unlike
the deterministic greedy return). The highest score wins; a tie keeps the first candidate.
Writes OUT/tuning.csv (one row per run) and OUT/tuning.md (the score table) and prints the winner.

Usage: /usr/bin/python3 scripts/tune_deepsea.py build/ige [OUT (runs/tune-deepsea)] [JOBS (2)]
"""
import concurrent.futures
import csv
import json
import os
import statistics
import subprocess
import sys

IGE = os.path.abspath(sys.argv[1])
OUT = sys.argv[2] if len(sys.argv) > 2 else "runs/tune-deepsea"
JOBS = int(sys.argv[3]) if len(sys.argv) > 3 else 2

METHODS = ["rl", "count", "icm", "rnd", "ige"]
SEEDS = [101, 102]
BUDGET = {64: 10_000_000, 128: 20_000_000}  # env steps per run, every method alike
# Candidates: DeepSea's defaults before this tuning (64-step rollouts, GAE lambda 1, entropy
# 0.01: chosen on IGE runs), the same with entropy 0.03 (the knob the IGE stall analysis, README
# "Why IGE stalls at 128 and 192", pointed at), and the engine's generic PPO defaults (16-step
# rollouts, GAE lambda 0.95, entropy 0.01: the usual published values, chosen on no DeepSea run).
# Every key is spelled out, so a candidate means the same whatever the scene's defaults are now
# (the winner became them on 20 December).
OLD = {"rollout_steps": 64, "gae_lambda": 1.0}
CANDIDATES = {
    "ent0.01": {"ppo": {"ent_coef": 0.01, **OLD}},
    "ent0.03": {"ppo": {"ent_coef": 0.03, **OLD}},
    "generic": {"ppo": {"ent_coef": 0.01, "rollout_steps": 16, "gae_lambda": 0.95}},
}


def run(cand, size, method, seed):
    d = os.path.join(OUT, cand, "size%d" % size, method, "seed%d" % seed)
    summary = os.path.join(d, "summary.json")
    if os.path.exists(summary):
        with open(summary) as f:
            s = json.load(f)
        if s.get("completed"):
            return cand, size, method, seed, s
    os.makedirs(d, exist_ok=True)
    cfg = os.path.join(d, "tune_config.json")
    with open(cfg, "w") as f:
        json.dump(CANDIDATES[cand], f)
    cmd = [IGE, "train", "--scene", "deepsea", "--size", str(size), "--method", method,
           "--seed", str(seed), "--env-steps", str(BUDGET[size]), "--threads", "1",
           "--checkpoint-every", "0", "--config", cfg, "--quiet", "--out", d]
    subprocess.run(cmd, check=True)
    with open(summary) as f:
        return cand, size, method, seed, json.load(f)


def main():
    jobs = [(c, n, m, s) for c in CANDIDATES for n in BUDGET for m in METHODS for s in SEEDS]
    # Dearest first (the larger size), so the two workers finish together.
    jobs.sort(key=lambda j: -j[1])
    rows = []
    with concurrent.futures.ThreadPoolExecutor(JOBS) as pool:
        for i, (c, n, m, s, summ) in enumerate(pool.map(lambda j: run(*j), jobs)):
            rows.append({"candidate": c, "size": n, "method": m, "seed": s,
                         "env_steps": summ["env_steps"],
                         "final_eval_return_sample": summ["final_eval_return_sample"],
                         "final_eval_return": summ["final_eval_return"],
                         "wall_s": round(summ["wall_s"], 1)})
            print("tune %d/%d: %s size %d %s seed %d: sampled %.3f greedy %.3f" %
                  (i + 1, len(jobs), c, n, m, s, summ["final_eval_return_sample"],
                   summ["final_eval_return"]), file=sys.stderr, flush=True)
    rows.sort(key=lambda r: (r["candidate"], r["size"], r["method"], r["seed"]))
    with open(os.path.join(OUT, "tuning.csv"), "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    scores = {}
    lines = ["| candidate | " + " | ".join(METHODS) + " | score |",
             "|---" * (len(METHODS) + 2) + "|"]
    for c in CANDIDATES:
        per = [statistics.mean(r["final_eval_return_sample"] for r in rows
                               if r["candidate"] == c and r["method"] == m) for m in METHODS]
        scores[c] = statistics.mean(per)
        lines.append("| %s | " % c + " | ".join("%.3f" % p for p in per) +
                     " | %.3f |" % scores[c])
    best = max(CANDIDATES, key=lambda c: (scores[c], -list(CANDIDATES).index(c)))
    lines.append("")
    lines.append("Chosen: %s (%s)" % (best, json.dumps(CANDIDATES[best])))
    with open(os.path.join(OUT, "tuning.md"), "w") as f:
        f.write("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
