#!/usr/bin/env python3
"""The fast (kinematic) arm model against the full (dynamic) one under exploration (issue 37,
item 4): the scene's oracle with a share epsilon of random decisions (epsilon 1: a uniformly
random policy), on both models, episodes seeded alike. Per (arm, epsilon): success with a 95 %
Wilson interval, mean decisions, and the share of episodes that end at the time limit (a state
the oracle, still choosing 1 - epsilon of the decisions, could not finish from in time). Per
(epsilon, OI state before, skill): each model's distribution of outcomes (the OI state after
the decision) and their total-variation distance, so a reader sees where the models differ,
not only whether the successes match. Paired over the seeds met on both models: the exact
McNemar test of the successes, and the visit-weighted TV against its null (each seed's two
episodes swapped between the models at random, 2,000 times: what sampling alone gives).

Each episode is one `ige rollout --scene roman --policy oracle --epsilon E --seed K --json`;
finished episodes are appended to OUT/episodes.jsonl as they come, so a killed run goes on
where it was when started again. Writes OUT/arm_models.csv, OUT/arm_models_tv.csv,
OUT/arm_models_paired.csv and OUT/arm_models.md.

A model is an arm, kinematic or dynamic, at its default physics rate or ARM@HZ at another
(dynamic@2000: the full arm at 2,000 Hz), with any further scene flags as +FLAG=VALUE
(kinematic+kinematic-weld=false: the fast arm without its welded grasp); the paired statistics
compare the first two of --arms.

Usage: /usr/bin/python3 scripts/arm_models.py --ige build/ige --out DIR [--episodes 200]
       [--epsilons 0.1,0.3,0.5,1] [--arms kinematic,dynamic] [--case 7] [--jobs 2] [--no-run]
"""
import argparse
import collections
import concurrent.futures
import csv
import json
import math
import os
import subprocess
import sys
import threading
import time

import numpy as np

# The scene's OI order (scenes/roman/task.cpp oi_bit: skill k does OI state k).
OI = ["drawer_open", "cover_removed", "door_open", "rack_placed", "vial_in_rack",
      "rack_on_conveyor", "button_pressed"]


def bits(oi):
    return "".join("1" if oi[k] else "0" for k in OI)


def model_flags(model):
    """A model name, ARM[@HZ][+FLAG=VALUE...], as ige's scene flags: dynamic@2000 is the full arm
    at a 2,000 Hz physics rate, kinematic+kinematic-stall=false the fast arm without its stall
    rule. None when it is not one."""
    head, *extra = model.split("+")
    arm, _, hz = head.partition("@")
    if arm not in ("kinematic", "dynamic") or (hz and not (hz.isdigit() and 100 <= int(hz) <= 10000)):
        return None
    flags = ["--arm", arm] + (["--physics-hz", hz] if hz else [])
    for e in extra:
        name, eq, value = e.partition("=")
        # The arm, rate and case are the model's and the script's; the rest of rollout's own
        # options (not scene flags) would change the episode, not the model.
        if not eq or not name or not value or name in (
                "arm", "physics-hz", "case", "seed", "policy", "epsilon", "json", "scene",
                "actions", "checkpoint", "greedy", "probe"):
            return None
        flags += ["--" + name, value]
    return flags


def episode(ige, arm, eps, case, seed):
    cmd = [ige, "rollout", "--scene", "roman"] + model_flags(arm) + [
        "--case", str(case), "--policy", "oracle", "--epsilon", str(eps), "--seed", str(seed),
        "--json"]
    p = subprocess.run(cmd, capture_output=True, text=True)
    if p.returncode != 0:
        raise RuntimeError(" ".join(cmd) + ": " + p.stderr.strip()[-300:])
    rows = [json.loads(l) for l in p.stdout.splitlines() if l.startswith("{")]
    before = "0" * len(OI)
    steps = []
    for r in rows:
        after = bits(r["oi"])
        steps.append([before, r["skill"], after])
        before = after
    last = rows[-1]
    return {"arm": arm, "epsilon": eps, "seed": seed, "decisions": len(rows),
            "success": bool(last["terminated"]), "truncated": bool(last["truncated"]),
            "steps": steps}


def wilson(k, n, z=1.96):
    if n == 0:
        return (float("nan"), float("nan"))
    p = k / n
    d = 1 + z * z / n
    c = (p + z * z / (2 * n)) / d
    h = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / d
    return (max(0.0, c - h), min(1.0, c + h))


def undone(step):
    """A decision that undid a sub-task: an OI bit that was 1 before and is 0 after."""
    before, _, after = step
    return any(b == "1" and a == "0" for b, a in zip(before, after))


def mcnemar(b, c):
    """Exact two-sided McNemar p: b, c the discordant pairs (success on one model only)."""
    n = b + c
    if n == 0:
        return 1.0
    return min(1.0, 2 * sum(math.comb(n, i) for i in range(min(b, c) + 1)) / 2 ** n)


def weighted_tv(a, b, cells, min_visits=20):
    """Visit-weighted TV over the (pair, outcome) count vectors a, b (last axis: cells); cells:
    one index array per pair. Pairs with fewer than min_visits on either side count 0."""
    num = np.zeros(a.shape[:-1])
    den = np.zeros(a.shape[:-1])
    for idx in cells:
        ca, cb = a[..., idx], b[..., idx]
        na, nb = ca.sum(-1), cb.sum(-1)
        ok = (na >= min_visits) & (nb >= min_visits)
        tv = 0.5 * np.abs(ca / np.maximum(na, 1)[..., None] - cb / np.maximum(nb, 1)[..., None]).sum(-1)
        num += np.where(ok, tv * (na + nb), 0)
        den += np.where(ok, na + nb, 0)
    return num / np.maximum(den, 1)


def paired_seeds(done, arms, eps):
    """The seeds played at `eps` on both models, in order."""
    return sorted(s for (ar, ep, s) in done if ar == arms[0] and ep == eps and
                  (arms[1], eps, s) in done)


def paired_null(done, arms, eps, seeds, reps=2000, seed=0):
    """The weighted TV that sampling alone gives over `seeds` (paired_seeds, not empty): each
    seed's two episodes' arm labels swapped at random (a paired permutation test at the episode
    level, so the visits within one episode stay together). Returns (observed, null mean, null
    95th percentile, p)."""
    keys = {}
    rows = []
    for arm in arms:
        for s in seeds:
            c = collections.Counter((b, k, o) for b, k, o in done[(arm, eps, s)]["steps"])
            for key in c:
                keys.setdefault(key, len(keys))
            rows.append(c)
    per = np.zeros((2, len(seeds), len(keys)))
    for i, c in enumerate(rows):
        for key, n in c.items():
            per[i // len(seeds), i % len(seeds), keys[key]] = n
    by_pair = collections.defaultdict(list)
    for (b, k, o), j in keys.items():
        by_pair[(b, k)].append(j)
    cells = [np.array(v) for v in by_pair.values()]
    kin, dyn = per[0].sum(0), per[1].sum(0)
    observed = float(weighted_tv(kin, dyn, cells))
    rng = np.random.default_rng(seed)
    w = rng.integers(0, 2, size=(reps, len(seeds))).astype(float)
    a = kin + w @ (per[1] - per[0])
    null = weighted_tv(a, (kin + dyn) - a, cells)
    p = (1 + int((null >= observed - 1e-12).sum())) / (reps + 1)
    return observed, float(null.mean()), float(np.percentile(null, 95)), p


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--ige", default="build/ige")
    ap.add_argument("--out", required=True)
    ap.add_argument("--episodes", type=int, default=200)
    ap.add_argument("--epsilons", default="0.1,0.3,0.5,1")
    ap.add_argument("--arms", default="kinematic,dynamic")
    ap.add_argument("--case", type=int, default=7)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--no-run", action="store_true",
                    help="only the tables, from the episodes already in OUT/episodes.jsonl")
    a = ap.parse_args()
    epsilons = [float(e) for e in a.epsilons.split(",")]
    arms = a.arms.split(",")
    for arm in arms:
        if model_flags(arm) is None:
            sys.exit("arm_models: --arms takes kinematic and/or dynamic, each with an optional "
                     "@HZ physics rate (100 to 10000) and +FLAG=VALUE scene flags (e.g. "
                     "dynamic@2000, kinematic+kinematic-stall=false), not '%s'" % arm)
    if a.episodes < 1 or a.jobs < 1 or any(not 0 <= e <= 1 for e in epsilons):
        sys.exit("arm_models: --episodes and --jobs >= 1, --epsilons in [0, 1]")
    os.makedirs(a.out, exist_ok=True)
    journal = os.path.join(a.out, "episodes.jsonl")
    done = {}
    if os.path.exists(journal):
        with open(journal) as f:
            for line in f:
                try:
                    e = json.loads(line)
                except json.JSONDecodeError:
                    continue  # a line cut by a kill: computed again
                done[(e["arm"], e["epsilon"], e["seed"])] = e
    todo = [(arm, eps, s) for eps in epsilons for s in range(1, a.episodes + 1) for arm in arms
            if (arm, eps, s) not in done and not a.no_run]
    lock = threading.Lock()
    t0, finished = time.time(), 0
    if todo:
        print("arm_models: %d episodes to run (%d kept)" % (len(todo), len(done)), file=sys.stderr)
    with open(journal, "a") as out, concurrent.futures.ThreadPoolExecutor(a.jobs) as pool:
        futures = [pool.submit(episode, a.ige, arm, eps, a.case, s) for arm, eps, s in todo]
        for fut in concurrent.futures.as_completed(futures):
            e = fut.result()
            with lock:
                out.write(json.dumps(e) + "\n")
                out.flush()
                os.fsync(out.fileno())
                done[(e["arm"], e["epsilon"], e["seed"])] = e
                finished += 1
                el = time.time() - t0
                if finished % 10 == 0 or finished == len(todo):
                    eta = el / finished * (len(todo) - finished)
                    print("arm_models: %d/%d episodes, %.0f s elapsed, ETA %.0f s" %
                          (finished, len(todo), el, eta), file=sys.stderr)

    # Per (arm, epsilon): success, interval, decisions, time-limit share.
    rows = []
    for eps in epsilons:
        for arm in arms:
            eps_ = [e for (ar, ep, _), e in done.items() if ar == arm and ep == eps]
            n = len(eps_)
            k = sum(e["success"] for e in eps_)
            lo, hi = wilson(k, n)
            rows.append({"arm": arm, "epsilon": eps, "episodes": n, "success": k / n if n else 0,
                         "ci_low": lo, "ci_high": hi,
                         "mean_decisions": sum(e["decisions"] for e in eps_) / max(1, n),
                         "time_limit_share": sum(e["truncated"] for e in eps_) / max(1, n),
                         "undone_episode_share": sum(any(undone(st) for st in e["steps"])
                                                     for e in eps_) / max(1, n),
                         "undone_decisions": sum(undone(st) for e in eps_ for st in e["steps"]),
                         "top_undone": ";".join(
                             "%s>%s>%s:%d" % (k + (c,)) for k, c in collections.Counter(
                                 tuple(st) for e in eps_ for st in e["steps"] if undone(st)
                             ).most_common(2))})
    with open(os.path.join(a.out, "arm_models.csv"), "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0].keys()))
        w.writeheader()
        for r in rows:
            w.writerow({k: (round(v, 4) if isinstance(v, float) else v) for k, v in r.items()})

    # Per (epsilon, OI before, skill): outcome distributions and their TV distance.
    tv_rows = []
    for eps in epsilons:
        dist = {arm: collections.defaultdict(collections.Counter) for arm in arms}
        for (arm, ep, _), e in done.items():
            if ep != eps or arm not in dist:  # a model of the journal not asked for
                continue
            for before, skill, after in e["steps"]:
                dist[arm][(before, skill)][after] += 1
        if len(arms) < 2:
            continue
        ka, kb = arms[0], arms[1]
        for key in sorted(set(dist[ka]) | set(dist[kb])):
            ca, cb = dist[ka][key], dist[kb][key]
            na, nb = sum(ca.values()), sum(cb.values())
            if na == 0 or nb == 0:
                tv = float("nan")
            else:
                tv = 0.5 * sum(abs(ca[o] / na - cb[o] / nb) for o in set(ca) | set(cb))
            tv_rows.append({"epsilon": eps, "oi_before": key[0], "skill": key[1],
                            "n_" + ka: na, "n_" + kb: nb, "tv": tv,
                            "top_" + ka: ";".join("%s:%d" % x for x in ca.most_common(3)),
                            "top_" + kb: ";".join("%s:%d" % x for x in cb.most_common(3))})
    if tv_rows:
        with open(os.path.join(a.out, "arm_models_tv.csv"), "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=list(tv_rows[0].keys()))
            w.writeheader()
            for r in tv_rows:
                w.writerow({k: (round(v, 4) if isinstance(v, float) else v) for k, v in r.items()})

    # Paired over seeds: the successes' exact McNemar test, the outcome TV against its null.
    paired = []
    if len(arms) >= 2:
        for eps in epsilons:
            seeds = paired_seeds(done, arms, eps)
            if not seeds:
                continue
            b = sum(done[(arms[0], eps, s)]["success"] and not done[(arms[1], eps, s)]["success"]
                    for s in seeds)
            c = sum(done[(arms[1], eps, s)]["success"] and not done[(arms[0], eps, s)]["success"]
                    for s in seeds)
            tv, null_mean, null_95, tv_p = paired_null(done, arms, eps, seeds)
            paired.append({"epsilon": eps, "paired_episodes": len(seeds),
                           "success_%s_only" % arms[0]: b, "success_%s_only" % arms[1]: c,
                           "mcnemar_p": mcnemar(b, c), "weighted_tv": tv,
                           "tv_null_mean": null_mean, "tv_null_p95": null_95, "tv_p": tv_p})
        if paired:
            with open(os.path.join(a.out, "arm_models_paired.csv"), "w", newline="") as f:
                w = csv.DictWriter(f, fieldnames=list(paired[0].keys()))
                w.writeheader()
                for r in paired:
                    w.writerow({k: (round(v, 4) if isinstance(v, float) else v)
                                for k, v in r.items()})

    # The summary page.
    md = ["# The arm models under exploration (case %d): %s" % (a.case, ", ".join(arms)), "",
          "Policy: the scene's oracle with a share epsilon of uniformly random decisions (epsilon 1: "
          "a random policy); no rater is involved. Episodes seeded 1..N alike on both models. "
          "Success with a 95 % Wilson interval; time_limit_share: episodes ended at the time limit; "
          "undone: decisions that undid a sub-task done before (an OI state from 1 to 0), the share "
          "of episodes with one and the most common (OI before > skill > OI after).",
          "", "| epsilon | arm | episodes | success [95 % CI] | mean decisions | time-limit share "
          "| episodes with a sub-task undone | undoing decisions (most common) |",
          "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        md.append("| %g | %s | %d | %.3f [%.3f, %.3f] | %.1f | %.3f | %.3f | %d (%s) |" %
                  (r["epsilon"], r["arm"], r["episodes"], r["success"], r["ci_low"], r["ci_high"],
                   r["mean_decisions"], r["time_limit_share"], r["undone_episode_share"],
                   r["undone_decisions"], r["top_undone"].replace(";", "; ") or "none"))
    if tv_rows:
        md += ["", "Outcome distributions per (OI state before, skill): total-variation distance "
               "between the models, pairs met at least 20 times on each, weighted by visits:", "",
               "| epsilon | pairs | weighted TV | largest TV (OI before, skill, n %s / %s) |" %
               (arms[0], arms[1]),
               "|---|---|---|---|"]
        for eps in epsilons:
            ok = [r for r in tv_rows if r["epsilon"] == eps and not math.isnan(r["tv"]) and
                  r["n_" + arms[0]] >= 20 and r["n_" + arms[1]] >= 20]
            if not ok:
                continue
            wsum = sum(r["n_" + arms[0]] + r["n_" + arms[1]] for r in ok)
            wtv = sum(r["tv"] * (r["n_" + arms[0]] + r["n_" + arms[1]]) for r in ok) / wsum
            top = max(ok, key=lambda r: r["tv"])
            md.append("| %g | %d | %.3f | %.3f (%s, %s, %d / %d) |" %
                      (eps, len(ok), wtv, top["tv"], top["oi_before"], top["skill"],
                       top["n_" + arms[0]], top["n_" + arms[1]]))
        md += ["", "OI bits in the order " + ", ".join(OI) + "."]
    if paired:
        md += ["", "Paired over the seeds met on both models: episodes that succeeded on one model "
               "only, with the exact McNemar p; the weighted TV against what sampling alone gives "
               "(2,000 random swaps of each seed's two episodes between the models: the null's "
               "mean and 95th percentile, and p = the share of swaps at least as far apart):", "",
               "| epsilon | paired episodes | success on %s only / %s only | McNemar p | weighted TV "
               "| null mean [95th pct] | p |" % (arms[0], arms[1]), "|---|---|---|---|---|---|---|"]
        for r in paired:
            md.append("| %g | %d | %d / %d | %s | %.3f | %.3f [%.3f] | %s |" %
                      (r["epsilon"], r["paired_episodes"], r["success_%s_only" % arms[0]],
                       r["success_%s_only" % arms[1]],
                       "%.3f" % r["mcnemar_p"] if r["mcnemar_p"] >= 0.001 else "< 0.001",
                       r["weighted_tv"],
                       r["tv_null_mean"], r["tv_null_p95"],
                       "%.3f" % r["tv_p"] if r["tv_p"] >= 0.001 else "< 0.001"))
    with open(os.path.join(a.out, "arm_models.md"), "w") as f:
        f.write("\n".join(md) + "\n")
    print(json.dumps({"episodes": len(done), "out": a.out}))


if __name__ == "__main__":
    main()
