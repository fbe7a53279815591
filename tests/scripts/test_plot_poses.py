#!/usr/bin/env python3
"""scripts/plot_poses.py on hand-made `ige render --poses` rows: an object's track (its first
shape, in clock order, time from the clock and the rate, the tilt from its quaternion), a figure
written, and the bad inputs refused with a message and a non-zero exit.

Usage: /usr/bin/python3 tests/scripts/test_plot_poses.py
"""
import math
import os
import subprocess
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
SCRIPT = os.path.join(HERE, "..", "..", "scripts", "plot_poses.py")
sys.path.insert(0, os.path.dirname(SCRIPT))
import plot_poses  # noqa: E402

try:
    import matplotlib  # noqa: F401  (the figure; scripts/setup.sh installs it)
except ImportError as e:
    print("skipped: %s" % e)
    sys.exit(77)

failures = []


def check(cond, what):
    if not cond:
        failures.append(what)
        print("FAIL:", what)


with tempfile.TemporaryDirectory() as tmp:
    csv_path = os.path.join(tmp, "p.csv")
    s = math.sin(math.radians(45)), math.cos(math.radians(45))
    with open(csv_path, "w") as f:
        f.write("episode,clock,object,shape,x,y,z,qx,qy,qz,qw\n")
        # The vial upright at clock 0, tipped 90 degrees about x at 400; a second shape of it and
        # another object and episode, all to be left out.
        f.write("0,0,vial,7,0.5,0.28,0.05,0,0,0,1\n")
        f.write("0,0,vial,8,9,9,9,0,0,0,1\n")
        f.write("0,0,rack,9,1,1,1,0,0,0,1\n")
        f.write("0,400,vial,7,0.51,0.28,0.03,%f,0,0,%f\n" % s)
        f.write("1,0,vial,7,7,7,7,0,0,0,1\n")
    rows = plot_poses.track(csv_path, "vial", 0, 400)
    check(len(rows) == 2, "two rows of the vial's first shape in episode 0: %s" % rows)
    if len(rows) == 2:
        check(rows[0][0] == 0 and rows[1][0] == 1.0, "time = clock / rate: %s" % rows)
        check(abs(rows[0][4]) < 1e-6 and abs(rows[1][4] - 90) < 1e-3, "tilt 0 then 90: %s" % rows)
        check(rows[1][1:4] == (0.51, 0.28, 0.03), "the position: %s" % (rows[1],))
    out = os.path.join(tmp, "f.png")
    p = subprocess.run([sys.executable, SCRIPT, "--object", "vial", "--out", out, "--at",
                        "0.5,0.28", "a=%s@400" % csv_path], capture_output=True, text=True)
    check(p.returncode == 0 and os.path.getsize(out) > 1000, "a figure: %s" % p.stderr[-300:])
    for bad, what in ((["a=%s" % csv_path], "LABEL=POSES.csv@HZ"),
                      (["a=%s@0" % csv_path], "LABEL=POSES.csv@HZ"),
                      (["--at", "1", "a=%s@400" % csv_path], "--at"),
                      (["--episode", "3", "a=%s@400" % csv_path], "no 'vial' rows"),
                      (["a=%s@400" % os.path.join(tmp, "none.csv")], "cannot read"),
                      (["a=%s@400" % SCRIPT], "is not an `ige render --poses` file")):
        p = subprocess.run([sys.executable, SCRIPT, "--object", "vial", "--out",
                            os.path.join(tmp, "bad.png"), *bad], capture_output=True, text=True)
        check(p.returncode != 0 and what in p.stderr and
              not os.path.exists(os.path.join(tmp, "bad.png")), "%s: %s" % (bad, p.stderr[-200:]))

print("%d failure(s)" % len(failures) if failures else "all plot_poses checks passed")
sys.exit(1 if failures else 0)
