#!/usr/bin/python3
"""Figures of `ige experiment` from the CSVs it wrote into DIR.

DIR/returns.png: normalised evaluation return against env steps, mean and std shading over
seeds (greedy policy; dashed: the sampling policy's mean, where the runs evaluated it; dotted:
an untrained policy's one evaluation), one panel per DeepSea size (the `size` column; for ROMAN
it holds the task case, e.g. "case7"), one colour per method (and lambda when several), the
legend beside the last panel, each method named with its rater (from DIR/summary.csv's rater,
error_model and error_rate columns, where it has them). Where the runs measured partial progress (curves.csv's
eval_progress: the share of the task's sub-goals reached, DeepSea's rows kept on the optimal path,
ROMAN's sub-tasks done), a second row of panels shows it the same way.
DIR/lambda_sensitivity.png (when DIR/final.csv holds more than one lambda): final normalised
return against lambda per method and size.
"""
import csv
import os
import sys
from collections import defaultdict

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def read(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def panel_key(p):
    return (0, int(p), "") if p.isdigit() else (1, 0, p)


def title(p):
    return f"DeepSea {p} x {p}" if p.isdigit() else f"ROMAN {p.replace('case', 'case ')}"


def rater_text(row):
    """A summary.csv row's rater as the legend names it ("no rater" for a method without one)."""
    rater = row.get("rater") or "none"
    if rater == "none":
        return "no rater"
    model, rate = row.get("error_model") or "", row.get("error_rate") or ""
    if rater == "rules":
        return "rater rules, exact oracle" if model in ("", "none") else f"rater rules, {model} p={rate}"
    return f"rater {rater}"


def raters(out):
    """method -> its rater text, from DIR/summary.csv (grids from before it named none)."""
    path = os.path.join(out, "summary.csv")
    if not os.path.exists(path):
        return {}
    return {r["method"]: rater_text(r) for r in read(path)}


RATERS = {}


def suffix(label):
    text = RATERS.get(label.split(" (lambda")[0], "")
    return f"; {text}" if text else ""


def main(out):
    RATERS.update(raters(out))
    curves = read(os.path.join(out, "curves.csv"))
    finals = read(os.path.join(out, "final.csv"))
    sizes = sorted({r["size"] for r in curves} | {r["size"] for r in finals}, key=panel_key)
    lambdas = sorted({float(r["lambda"]) for r in finals})
    # One colour per method (and lambda) across panels, distinct for up to 20.
    labels = sorted({r["method"] + (f" (lambda {float(r['lambda']):g})" if len(lambdas) > 1 else "")
                     for r in curves})
    cmap = plt.get_cmap("tab10" if len(labels) <= 10 else "tab20")
    colour = {label: cmap(i % cmap.N) for i, label in enumerate(labels)}
    # (older grids' curves.csv has no eval_progress column)
    progress = any(r.get("eval_progress") for r in curves)
    metrics = [("eval_return", "eval_return_sample", "normalised eval return")]
    if progress:
        metrics.append(("eval_progress", "eval_progress_sample", "eval progress (sub-goals reached)"))
    fig, all_axes = plt.subplots(len(metrics), len(sizes), figsize=(5 * len(sizes) + 2.6, 4 * len(metrics)),
                                 squeeze=False)
    for (key, key_sample, ylabel), row_axes in zip(metrics, all_axes):
        draw_row(row_axes, sizes, curves, lambdas, colour, key, key_sample, ylabel)
    axes = all_axes[:1]
    legend(axes)
    fig.tight_layout()
    fig.savefig(os.path.join(out, "returns.png"), dpi=120)
    print(os.path.join(out, "returns.png"))
    lambda_figure(out, finals, sizes, lambdas)


def draw_row(axes, sizes, curves, lambdas, colour, key, key_sample, ylabel):
    for ax, size in zip(axes, sizes):
        groups = defaultdict(lambda: defaultdict(dict))
        sampled = defaultdict(lambda: defaultdict(dict))  # the sampling policy's, when evaluated
        for r in curves:
            if r["size"] != size or not r.get(key):
                continue
            label = r["method"] + (f" (lambda {float(r['lambda']):g})" if len(lambdas) > 1 else "")
            groups[label][int(r["seed"])][int(r["env_steps"])] = float(r[key])
            if r.get(key_sample):
                sampled[label][int(r["seed"])][int(r["env_steps"])] = float(r[key_sample])
        for label, seeds in sorted(groups.items()):
            steps = sorted({s for run in seeds.values() for s in run})
            c = colour[label]
            if len(steps) == 1:  # an untrained policy: one evaluation, drawn flat
                vals = np.array([run[steps[0]] for run in seeds.values()])
                ax.axhline(vals.mean(), linestyle=":", linewidth=2, color=c,
                           label=f"{label} ({len(vals)} seeds, no training{suffix(label)})")
                continue
            # Seeds share the evaluation steps when their configs match; else the common ones.
            common = [s for s in steps if all(s in run for run in seeds.values())]
            y = np.array([[run[s] for s in common] for run in seeds.values()])
            x = np.array(common)
            m, sd = y.mean(axis=0), y.std(axis=0)
            ax.plot(x, m, color=c, marker="o", markersize=3, label=f"{label} ({len(seeds)} seeds{suffix(label)})")
            ax.fill_between(x, m - sd, m + sd, color=c, alpha=0.12, linewidth=0)
            ss = sampled.get(label, {})
            if ss and all(s in ss.get(k, {}) for k in seeds for s in common):
                ys = np.array([[ss[k][s] for s in common] for k in seeds])
                ax.plot(x, ys.mean(axis=0), linestyle="--", color=c)
        ax.set_title(title(size))
        ax.set_xlabel("env steps")
        ax.set_ylabel(ylabel)
        ax.set_ylim(-0.05, 1.05)
        ax.grid(alpha=0.3)


def legend(axes):
    handles, names = axes[0][-1].get_legend_handles_labels()
    for ax in axes[0][:-1]:  # methods only some panels have
        for h, n in zip(*ax.get_legend_handles_labels()):
            if n not in names:
                handles.append(h)
                names.append(n)
    handles.append(plt.Line2D([], [], color="grey", linestyle="--"))
    names.append("dashed: the sampling policy")
    handles.append(plt.Rectangle((0, 0), 1, 1, color="grey", alpha=0.12))
    names.append("band: +- std over seeds")
    axes[0][-1].legend(handles, names, fontsize=8, loc="upper left", bbox_to_anchor=(1.02, 1.0))


def lambda_figure(out, finals, sizes, lambdas):
    if len(lambdas) > 1:
        fig, axes = plt.subplots(1, len(sizes), figsize=(5 * len(sizes), 4), squeeze=False)
        with open(os.path.join(out, "lambda_sensitivity.csv"), "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(["size", "method", "lambda", "mean_final_eval_return", "std", "seeds"])
            for ax, size in zip(axes[0], sizes):
                by = defaultdict(lambda: defaultdict(list))
                for r in finals:
                    if r["size"] == size:
                        by[r["method"]][float(r["lambda"])].append(float(r["final_eval_return"]))
                for method, d in sorted(by.items()):
                    ls = sorted(d)
                    m = np.array([np.mean(d[l]) for l in ls])
                    sd = np.array([np.std(d[l]) for l in ls])
                    for l, a, b in zip(ls, m, sd):
                        w.writerow([size, method, l, a, b, len(d[l])])
                    ax.errorbar(ls, m, yerr=sd, marker="o", capsize=3, label=method)
                ax.set_xscale("log")
                ax.set_title(f"{title(size)}: lambda sensitivity")
                ax.set_xlabel("lambda_i")
                ax.set_ylabel("final normalised eval return")
                ax.set_ylim(-0.05, 1.05)
                ax.grid(alpha=0.3)
                ax.legend(fontsize=8)
        fig.tight_layout()
        fig.savefig(os.path.join(out, "lambda_sensitivity.png"), dpi=120)
        print(os.path.join(out, "lambda_sensitivity.png"))


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit("usage: plot_experiment.py DIR")
    main(sys.argv[1])
