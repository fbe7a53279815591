#!/usr/bin/python3
"""The figure of `ige robustness` from DIR/robustness.csv: DIR/robustness.png.

One heatmap per model (the CSV's run column, in its order): x the task case (1..7, the horizon),
y the gating-observation noise in cm, growing from top to bottom, each cell's text its success
rate and, in brackets, its mean partial progress (the `progress` column: the share of the case's
sub-tasks done, where the CSV has it). Cells the grid has not finished yet stay blank.

Usage: plot_robustness.py DIR
"""
import csv
import math
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def main(out):
    with open(os.path.join(out, "robustness.csv"), newline="") as f:
        rows = list(csv.DictReader(f))
    models = []
    for r in rows:
        if r["run"] not in models:
            models.append(r["run"])
    if not models:
        sys.exit("plot_robustness.py: robustness.csv has no rows")
    cases = sorted({int(r["case"]) for r in rows})
    noises = sorted({float(r["noise"]) for r in rows})
    cols = min(len(models), 3)
    nrows = math.ceil(len(models) / cols)
    fig, axes = plt.subplots(nrows, cols, squeeze=False, constrained_layout=True,
                             figsize=(max(0.8 * len(cases), 2.8) * cols + 2,
                                      max(0.55 * len(noises), 1.0) * nrows + 1.5))
    image = None
    for k, model in enumerate(models):
        ax = axes[k // cols][k % cols]
        grid = np.full((len(noises), len(cases)), np.nan)
        prog = np.full((len(noises), len(cases)), np.nan)
        info = ""
        for r in rows:
            if r["run"] != model:
                continue
            at = noises.index(float(r["noise"])), cases.index(int(r["case"]))
            grid[at] = float(r["success_rate"])
            if r.get("progress"):  # empty (or absent) in grids from before it was measured
                prog[at] = float(r["progress"])
            info = r["method"] + (f", seed {r['seed']}" if r["seed"] else "") + f", {r['episodes']} episodes"
            if r.get("rater") and r["rater"] != "none":  # the rater it trained with
                info += f"\nrater: {r['rater']}"
        image = ax.imshow(grid, vmin=0, vmax=1, cmap="RdYlGn", aspect="auto")
        for i in range(len(noises)):
            for j in range(len(cases)):
                if not np.isnan(grid[i, j]):
                    text = f"{grid[i, j]:.2f}"
                    if not np.isnan(prog[i, j]):
                        text += f"\n({prog[i, j]:.2f})"
                    ax.text(j, i, text, ha="center", va="center", fontsize=7)
        ax.set_xticks(range(len(cases)), [str(c) for c in cases])
        ax.set_yticks(range(len(noises)), [f"{n:g}" for n in noises])
        ax.set_xlabel("task case (horizon)")
        if k % cols == 0:
            ax.set_ylabel("gating noise (cm)")
        # The model (method, seed, episodes) first; then where it came from. An `ige experiment`
        # run (EXP/caseC/METHOD/lambdaL/seedS) is told from another model of the same method and
        # seed by its experiment folder EXP (its last two parts) and a lambda other than the
        # default; any other model by its folder's last two parts.
        parts = [q for q in model.rstrip("/").split("/") if q]
        method = info.split(",")[0]
        if len(parts) >= 3 and parts[-1].startswith("seed") and parts[-2].startswith("lambda"):
            head = parts[:-3]
            if head and head[-1].startswith("case"):
                head = head[:-1]
            short = "/".join(head[-2:])
            lam = parts[-2][len("lambda"):]
            if lam != "default":
                short += (", " if short else "") + f"lambda {lam}"
        else:
            short = "/".join(parts[-2:]) if parts else model
        sub = "" if short in ("", method) else f"\n{short}"
        ax.set_title(f"{info}{sub}", fontsize=9)
    for k in range(len(models), nrows * cols):
        axes[k // cols][k % cols].axis("off")
    fig.colorbar(image, ax=axes.ravel().tolist(), shrink=0.8,
                 label="success rate (in brackets: mean progress)")
    path = os.path.join(out, "robustness.png")
    fig.savefig(path, dpi=120)
    print(path, file=sys.stderr)


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit(__doc__)
    main(sys.argv[1])
