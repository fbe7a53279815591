"""`ige robustness`: a trained ROMAN run and the oracle over a small grid of cases x gating noise;
the CSV and the PNG; a SIGKILL mid-grid and a rerun give the same CSV as an unbroken run (on
another thread count); a ROMAN checkpoint through `ige eval`; bad input is refused (exit 2).

Usage: test_robustness.py path/to/ige
"""
import csv
import json
import os
import signal
import subprocess
import sys
import tempfile
import time

IGE = sys.argv[1]
HEADER = ["run", "method", "seed", "case", "noise", "episodes", "successes", "success_rate",
          "ci_low", "ci_high", "mean_decisions", "progress", "rater"]
# Small and fast: the kinematic arm, the ground-truth visibility rule, 8 s episodes.
FAST = ["--arm", "kinematic", "--perception", "truth", "--episode-s", "8"]
failures = []


def check(cond, msg):
    if not cond:
        failures.append(msg)
        print("FAIL:", msg)


def ige(*args, timeout=300):
    return subprocess.run([IGE, *args], capture_output=True, text=True, timeout=timeout)


def journal_lines(out):
    try:
        with open(os.path.join(out, "robustness.cells.jsonl")) as f:
            return f.read().count("\n")
    except FileNotFoundError:
        return 0


with tempfile.TemporaryDirectory() as tmp:
    run = os.path.join(tmp, "roman-rl")
    p = ige("train", "--scene", "roman", "--case", "1", "--env-steps", "64", "--envs", "4",
            "--eval-envs", "2", "--evals", "1", "--rollout-steps", "16", "--seed", "4", *FAST,
            "--out", run, "--quiet")
    check(p.returncode == 0, f"roman train: exit {p.returncode}: {p.stderr.strip()}")

    # The ROMAN checkpoint through `ige eval`, on another case than it was trained on.
    p = ige("eval", "--scene", "roman", "--policy", "checkpoint", "--checkpoint", run, "--case",
            "2", "--episodes", "2", "--json")
    check(p.returncode == 0, f"roman eval: exit {p.returncode}: {p.stderr.strip()}")
    if p.returncode == 0:
        r = json.loads(p.stdout.splitlines()[-1])
        check(r["case"] == 2 and r["trained_variant"] == "case1" and r["arm"] == "kinematic",
              f"the run's flags, the given case: {r}")

    grid = ["--runs", run, "oracle", "--cases", "1-2", "--noise-cm", "0,0.5", "--episodes", "4",
            "--envs", "2", *FAST]
    full = os.path.join(tmp, "full")
    t0 = time.time()
    p = ige("robustness", *grid, "--threads", "2", "--out", full, "--quiet")
    wall = time.time() - t0
    check(p.returncode == 0, f"robustness: exit {p.returncode}: {p.stderr.strip()}")
    with open(os.path.join(full, "robustness.csv"), newline="") as f:
        rows = list(csv.reader(f))
    check(rows[0] == HEADER, f"header: {rows[0]}")
    body = rows[1:]
    check(len(body) == 8, f"2 models x 2 noise x 2 cases: {len(body)} rows")
    # Fixed order: model, then noise, then case.
    check([(r[0], r[4], r[3]) for r in body] ==
          [(m, n, c) for m in (run, "oracle") for n in ("0", "0.5") for c in ("1", "2")],
          f"grid order: {[(r[0], r[4], r[3]) for r in body]}")
    check(all(r[1] == "rl" and r[2] == "4" for r in body[:4]), "the run's method and seed")
    check(all(r[1] == "oracle" and r[2] == "" for r in body[4:]), "oracle: no seed")
    check(all(r[12] == "none" for r in body), f"rl and the oracle name no rater: {body}")
    check(all(r[5] == "4" and float(r[7]) == int(r[6]) / 4 for r in body), "episodes, rates")
    check(all(r[7] == "1.0000" for r in body[4:]), f"the oracle solves cases 1-2: {body[4:]}")
    # progress: the case's sub-tasks done; 1 where every episode succeeded, never below success
    check(all(r[11] == "1.0000" for r in body[4:]), f"the oracle's progress: {body[4:]}")
    check(all(float(r[7]) <= float(r[11]) <= 1 for r in body), f"progress: {body}")
    # ci_low, ci_high: the 95 % Wilson interval of 4 episodes (4 of 4: [0.5101, 1])
    check(all(0 <= float(r[8]) <= float(r[7]) <= float(r[9]) <= 1 for r in body),
          f"interval around the rate: {body}")
    check(all((r[8], r[9]) == ("0.5101", "1.0000") for r in body[4:]),
          f"the oracle's 4 of 4: {[(r[8], r[9]) for r in body[4:]]}")
    with open(os.path.join(full, "robustness.png"), "rb") as f:
        check(f.read(8) == b"\x89PNG\r\n\x1a\n", "robustness.png is a PNG")
    reference = open(os.path.join(full, "robustness.csv"), "rb").read()

    # Killed mid-grid (SIGKILL once two cells are in the journal), a torn line added as if the
    # kill had cut one short, then the same command again on 1 thread: the same CSV, and only the
    # missing cells computed.
    part = os.path.join(tmp, "part")
    proc = subprocess.Popen([IGE, "robustness", *grid, "--threads", "1", "--out", part,
                             "--quiet"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 120
    while journal_lines(part) < 2 and proc.poll() is None and time.time() < deadline:
        time.sleep(0.01)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    kept = journal_lines(part)
    check(proc.returncode == -signal.SIGKILL and 2 <= kept < 8,
          f"killed mid-grid (rc {proc.returncode}, {kept} of 8 cells kept)")
    with open(os.path.join(part, "robustness.cells.jsonl"), "a") as f:
        f.write('{"key": {"case": 1, "envs"')
    p = ige("robustness", *grid, "--threads", "1", "--out", part, "--quiet")
    check(p.returncode == 0, f"rerun: exit {p.returncode}: {p.stderr.strip()}")
    if p.returncode == 0:
        s = json.loads(p.stdout.splitlines()[-1])
        check(s["reused"] == kept and s["computed"] == 8 - kept, f"rerun reuses the cells: {s}")
    check(open(os.path.join(part, "robustness.csv"), "rb").read() == reference,
          "killed + rerun gives the unbroken run's CSV byte for byte")
    p = ige("robustness", *grid, "--out", part, "--quiet")
    if p.returncode == 0:
        s = json.loads(p.stdout.splitlines()[-1])
        check(s["computed"] == 0 and s["reused"] == 8, f"a third run computes nothing: {s}")
    check(open(os.path.join(part, "robustness.csv"), "rb").read() == reference, "still the same")

    # Bad input: exit 2, one line naming the flag.
    ds = os.path.join(tmp, "ds")
    ige("train", "--scene", "deepsea", "--size", "4", "--env-steps", "2048", "--envs", "64",
        "--evals", "1", "--out", ds, "--quiet")
    for args, words in [
        (["--runs", ds], ["--runs", "deepsea"]),
        (["--runs", os.path.join(tmp, "nothing")], ["--runs"]),
        (["--runs", "oracle", "--cases", "0-3"], ["--cases"]),
        (["--runs", "oracle", "--cases", "3-2"], ["--cases"]),
        (["--runs", "oracle", "--noise-cm", "0,3"], ["--noise-cm"]),
        (["--runs", "oracle", "oracle"], ["twice"]),
        (["--runs", "oracle", "--arm", "soft"], ["--arm"]),
    ]:
        p = ige("robustness", *args, "--episodes", "1", "--out", os.path.join(tmp, "bad"))
        err = p.stderr.strip()
        check(p.returncode == 2 and len(err.splitlines()) == 1 and all(w in err for w in words),
              f"{args}: exit 2 naming {words}: rc {p.returncode} {err!r}")
    check(not os.path.exists(os.path.join(tmp, "bad")), "nothing written on bad input")
    print(f"unbroken grid: {wall:.1f} s")

if failures:
    print(f"{len(failures)} failure(s)")
    sys.exit(1)
print("ok")
