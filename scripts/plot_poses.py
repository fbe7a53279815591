#!/usr/bin/env python3
"""One object's path from `ige render --poses` files, several runs in one figure: its height, its
tilt (the angle between its own z axis and the world's) and its horizontal distance from where
it started, against simulated time. For comparing models or physics rates on one episode (the
set-down of docs/results/roman.md Table 8b).

Usage: /usr/bin/python3 scripts/plot_poses.py --object vial --out FIG.png
           LABEL=POSES.csv@HZ [LABEL=POSES.csv@HZ ...] [--from S] [--to S] [--episode 0]
           [--at X,Y] [--title TEXT]
HZ: the run's physics rate (ROMAN's clock counts physics steps), e.g. kinematic=k.csv@400.
"""
import argparse
import csv
import math
import sys


def track(path, obj, episode, hz):
    """(t, x, y, z, tilt in degrees) of the object's first shape, in clock order."""
    rows, shape = [], None
    try:
        f = open(path)
    except OSError as e:
        sys.exit("plot_poses: cannot read %s: %s" % (path, e.strerror))
    with f:
        reader = csv.DictReader(f)
        need = {"episode", "clock", "object", "shape", "x", "y", "z", "qx", "qy", "qz", "qw"}
        if not need <= set(reader.fieldnames or []):
            sys.exit("plot_poses: %s is not an `ige render --poses` file (its header: %s)" %
                     (path, ",".join(reader.fieldnames or [])))
        for r in reader:
            if r["object"] != obj or int(r["episode"]) != episode:
                continue
            if shape is None:
                shape = r["shape"]
            if r["shape"] != shape:
                continue
            qx, qy = float(r["qx"]), float(r["qy"])
            tilt = math.degrees(math.acos(max(-1.0, min(1.0, 1 - 2 * (qx * qx + qy * qy)))))
            rows.append((int(r["clock"]) / hz, float(r["x"]), float(r["y"]), float(r["z"]), tilt))
    return rows


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("runs", nargs="+", help="LABEL=POSES.csv@HZ")
    ap.add_argument("--object", required=True)
    ap.add_argument("--out", required=True)
    ap.add_argument("--episode", type=int, default=0)
    ap.add_argument("--from", dest="t0", type=float, default=0.0)
    ap.add_argument("--to", dest="t1", type=float, default=float("inf"))
    ap.add_argument("--title", default="")
    ap.add_argument("--at", default="", help="X,Y: the horizontal distance is from this point "
                    "(default: where the object started)")
    a = ap.parse_args()
    at = None
    if a.at:
        try:
            at = [float(v) for v in a.at.split(",")]
        except ValueError:
            at = []
        if len(at) != 2:
            sys.exit("plot_poses: --at takes X,Y in metres, got '%s'" % a.at)
    runs = []
    for spec in a.runs:
        label, eq, rest = spec.partition("=")
        path, sep, hz = rest.rpartition("@")
        if not eq or not sep or not hz.isdigit() or int(hz) <= 0:
            sys.exit("plot_poses: a run is LABEL=POSES.csv@HZ (e.g. full=d.csv@1000), got '%s'" % spec)
        rows = track(path, a.object, a.episode, int(hz))
        if not rows:
            sys.exit("plot_poses: no '%s' rows of episode %d in %s" % (a.object, a.episode, path))
        runs.append((label, rows))
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(3, 1, figsize=(8, 7.5), sharex=True)
    styles = ["-", "--", "-.", ":"]
    for i, (label, rows) in enumerate(runs):
        x0, y0 = at if at else (rows[0][1], rows[0][2])
        st = dict(linestyle=styles[i % len(styles)], linewidth=1.6)
        sel = [r for r in rows if a.t0 <= r[0] <= a.t1]
        t = [r[0] for r in sel]
        ax[0].plot(t, [r[3] * 100 for r in sel], label=label, **st)
        ax[1].plot(t, [r[4] for r in sel], label=label, **st)
        ax[2].plot(t, [math.hypot(r[1] - x0, r[2] - y0) * 1000 for r in sel], label=label, **st)
    ax[0].set_ylabel("%s height (cm)" % a.object)
    ax[1].set_ylabel("tilt (degrees)")
    ax[2].set_ylabel("from (%.3f, %.3f), horizontally (mm)" % tuple(at) if at
                     else "from its start, horizontally (mm)")
    ax[2].set_xlabel("simulated time (s)")
    for x in ax:
        x.grid(alpha=0.3)
    ax[0].legend(fontsize=8)
    if a.title:
        ax[0].set_title(a.title, fontsize=9)
    fig.tight_layout()
    fig.savefig(a.out, dpi=110)
    print(a.out)


if __name__ == "__main__":
    main()
