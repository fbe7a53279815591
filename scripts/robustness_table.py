#!/usr/bin/env python3
"""Markdown tables from the robustness.csv files of `ige robustness`: one row per (model, noise),
one column per case, each cell the success rate with its 95 % Wilson interval (the CSV's ci_low,
ci_high) and, in parentheses, the mean partial progress. `--label RUN=NAME` names a model (the
default: method and seed). `--seeds` adds a second table that pools the models of one method
over their seeds: per (noise, case) the mean and population std of the seeds' success rates, and
the range.

Usage: /usr/bin/python3 scripts/robustness_table.py DIR/robustness.csv [MORE.csv ...]
       [--label RUN=NAME ...] [--seeds]
"""
import argparse
import csv
import statistics
import sys


def read(paths):
    rows = []
    for p in paths:
        with open(p, newline="") as f:
            for r in csv.DictReader(f):
                if "ci_low" not in r:
                    sys.exit(f"{p}: no ci_low column (a robustness.csv from before the Wilson "
                             "interval; rerun `ige robustness` on the same --out to rewrite it)")
                rows.append(r)
    return rows


def order(values):
    seen = []
    for v in values:
        if v not in seen:
            seen.append(v)
    return seen


def cell(r):
    s = f"{float(r['success_rate']):.2f} [{float(r['ci_low']):.2f}, {float(r['ci_high']):.2f}]"
    if r.get("progress"):
        s += f" ({float(r['progress']):.2f})"
    return s


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("csv", nargs="+")
    ap.add_argument("--label", action="append", default=[], help="RUN=NAME")
    ap.add_argument("--seeds", action="store_true", help="pool each method over its seeds")
    a = ap.parse_args()
    labels = {}
    for item in a.label:
        run, sep, name = item.partition("=")
        if not sep:
            sys.exit(f"--label {item}: write RUN=NAME")
        labels[run] = name
    rows = read(a.csv)
    if not rows:
        sys.exit("no rows")
    cases = sorted(order(r["case"] for r in rows), key=int)
    noises = sorted(order(r["noise"] for r in rows), key=float)

    def name(r):
        return labels.get(r["run"]) or (r["method"] + (f" s{r['seed']}" if r["seed"] else ""))

    by = {(name(r), r["noise"], r["case"]): r for r in rows}
    models = order(name(r) for r in rows)
    print("| model | rater | episodes | noise | " + " | ".join(f"case {c}" for c in cases) + " |")
    print("|---|---|---|---|" + "---|" * len(cases))
    for m in models:
        for n in noises:
            got = [by.get((m, n, c)) for c in cases]
            if not any(got):
                continue
            first = next(g for g in got if g)
            print(f"| {m} | {first['rater']} | {first['episodes']} | {n} cm | " +
                  " | ".join(cell(g) if g else "" for g in got) + " |")
    if not a.seeds:
        return
    print()
    methods = order(r["method"] for r in rows if r["seed"])
    print("| method | seeds | noise | " + " | ".join(f"case {c}" for c in cases) + " |")
    print("|---|---|---|" + "---|" * len(cases))
    for meth in methods:
        for n in noises:
            out, seeds = [], set()
            for c in cases:
                xs = [float(r["success_rate"]) for r in rows
                      if r["method"] == meth and r["noise"] == n and r["case"] == c and r["seed"]]
                seeds |= {r["seed"] for r in rows if r["method"] == meth and r["seed"]}
                out.append(f"{statistics.mean(xs):.2f} +- {statistics.pstdev(xs):.2f} "
                           f"({min(xs):.2f}-{max(xs):.2f})" if xs else "")
            print(f"| {meth} | {len(seeds)} | {n} cm | " + " | ".join(out) + " |")


if __name__ == "__main__":
    main()
