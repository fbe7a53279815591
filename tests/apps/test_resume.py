"""`ige train --resume`: a run killed with SIGKILL at a random update and resumed ends with the
metrics.csv (times aside) and the weights of an unbroken run, for IGE (rating dictionary and its
counters), RND (its networks, normalisers and discounted returns) and count (its table); bad
resumes are refused with exit 2 and a message naming what to change; and a ROMAN run (the fast
arm, case 1, a resume file per update) killed and resumed ends as the unbroken one.

Usage: test_resume.py path/to/ige
"""
import os
import random
import shutil
import signal
import subprocess
import sys
import tempfile
import time

IGE = sys.argv[1]
failures = []


def check(cond, msg):
    if not cond:
        failures.append(msg)
        print("FAIL:", msg)


# A sanitizer build's time limits are scaled (IGE_TEST_TIMEOUT_SCALE, set by ctest).
TIMEOUT_SCALE = float(os.environ.get("IGE_TEST_TIMEOUT_SCALE") or 1)


def ige(*args, timeout=300):
    return subprocess.run([IGE, *args], capture_output=True, text=True,
                          timeout=timeout * TIMEOUT_SCALE)


def metrics_without_times(path):
    # env_steps, then everything after wall_s and sps.
    with open(path) as f:
        return [",".join([r.split(",")[0]] + r.split(",")[3:]) for r in f.read().splitlines()]


def train_args(method, out, steps):
    return ["train", "--scene", "deepsea", "--size", "12", "--method", method, "--envs", "64",
            "--env-steps", str(steps), "--evals", "8", "--checkpoint-every", "2", "--seed", "3",
            "--quiet", "--out", out]


def roman_args(method, out, steps):
    # The fast arm on case 1, episodes of 12 s (envs are reset mid-run), a resume file per update.
    return ["train", "--scene", "roman", "--arm", "kinematic", "--case", "1", "--episode-s", "12",
            "--method", method, "--envs", "8", "--rollout-steps", "4", "--env-steps", str(steps),
            "--evals", "3", "--eval-envs", "2", "--checkpoint-every", "1", "--seed", "3",
            "--quiet", "--out", out]


def killed_and_resumed(method, tmp, rng, args=train_args, steps=600000, late=0.8):
    """Runs `method` unbroken and killed at a random update then resumed: (unbroken, resumed)."""
    full = os.path.join(tmp, method + "-full")
    t0 = time.time()
    p = ige(*args(method, full, steps))
    duration = time.time() - t0
    check(p.returncode == 0, "%s unbroken run: %s" % (method, p.stderr[-400:]))
    check(not os.path.exists(os.path.join(full, "checkpoint", "resume.bin")),
          "%s: a finished run keeps no resume file" % method)
    broken = os.path.join(tmp, method + "-broken")
    resume = os.path.join(broken, "checkpoint", "resume.bin")
    for attempt in range(5):
        shutil.rmtree(broken, ignore_errors=True)
        proc = subprocess.Popen([IGE, *args(method, broken, steps)],
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        t0 = time.time()
        while (not os.path.exists(resume) and proc.poll() is None
               and time.time() - t0 < 120 * TIMEOUT_SCALE):
            time.sleep(0.005)
        # Somewhere after the first resume file: any later update, mid-rollout or mid-write.
        time.sleep(rng.uniform(0.0, late * duration))
        if proc.poll() is None:
            proc.send_signal(signal.SIGKILL)
            proc.wait()
            break
        proc.wait()
    else:
        check(False, "%s: the run always finished before it could be killed" % method)
        return full, broken
    rows_at_kill = len(open(os.path.join(broken, "metrics.csv")).read().splitlines())
    print("%s: killed with %d metrics rows written" % (method, rows_at_kill - 1))
    check(os.path.exists(resume), "%s: a killed run left its resume file" % method)
    p = ige("train", "--resume", broken, "--threads", "1")
    check(p.returncode == 0, "%s resume: %s" % (method, p.stderr[-400:]))
    print("%s: %s" % (method, [l for l in p.stderr.splitlines() if "resumed" in l]))
    return full, broken


def main():
    rng = random.Random(int(os.environ.get("IGE_TEST_SEED", str(int(time.time())))))
    with tempfile.TemporaryDirectory() as tmp:
        for method in ("ige", "rnd", "count"):
            full, broken = killed_and_resumed(method, tmp, rng)
            a = metrics_without_times(os.path.join(full, "metrics.csv"))
            b = metrics_without_times(os.path.join(broken, "metrics.csv"))
            check(len(a) == 9, "%s: 8 evaluations in the unbroken run (%d rows)" % (method, len(a)))
            check(a == b, "%s: resumed metrics.csv differs:\n%s\n%s" % (method, a, b))
            wa = open(os.path.join(full, "checkpoint", "policy.json"), "rb").read()
            wb = open(os.path.join(broken, "checkpoint", "policy.json"), "rb").read()
            check(wa == wb, "%s: resumed weights differ from the unbroken run's" % method)

        # ige experiment: a grid killed mid-run and run again resumes the killed run and gives
        # the unbroken grid's curves.
        exp = ["experiment", "--scene", "deepsea", "--sizes", "12", "--methods", "rl,ige",
               "--seeds", "1", "--envs", "64", "--env-steps", "600000", "--evals", "8",
               "--checkpoint-every", "2", "--quiet"]
        p = ige(*exp, "--out", os.path.join(tmp, "exp-full"))
        check(p.returncode == 0, "experiment: " + p.stderr[-400:])
        out = os.path.join(tmp, "exp-broken")
        proc = subprocess.Popen([IGE, *exp, "--out", out], stdout=subprocess.DEVNULL,
                                stderr=subprocess.DEVNULL)
        resume = os.path.join(out, "size12", "ige", "lambdadefault", "seed1", "checkpoint",
                              "resume.bin")
        t0 = time.time()
        while (not os.path.exists(resume) and proc.poll() is None
               and time.time() - t0 < 120 * TIMEOUT_SCALE):
            time.sleep(0.005)
        time.sleep(rng.uniform(0.0, 1.0))
        killed = proc.poll() is None
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        p = ige(*[a for a in exp if a != "--quiet"], "--out", out)
        check(p.returncode == 0, "experiment rerun: " + p.stderr[-400:])
        check(not killed or "resumed at" in p.stderr, "the killed run was resumed: " + p.stderr)
        for f in ("curves.csv", "final.csv"):
            check(open(os.path.join(tmp, "exp-full", f)).read() == open(os.path.join(out, f)).read(),
                  "experiment %s after a kill equals the unbroken one's" % f)

        # A finished run has nothing to resume.
        p = ige("train", "--resume", os.path.join(tmp, "ige-full"))
        check(p.returncode == 2 and "finished" in p.stderr, "finished run: " + p.stderr)
        # The config is the run's own: other flags are refused.
        p = ige("train", "--resume", os.path.join(tmp, "ige-broken"), "--seed", "9")
        check(p.returncode == 2 and "--seed" in p.stderr, "extra flag: " + p.stderr)
        # No run there.
        p = ige("train", "--resume", os.path.join(tmp, "nothing"))
        check(p.returncode == 2 and "config.json" in p.stderr, "no run: " + p.stderr)
        # A truncated resume file: refused, the run's files left as they were.
        out = os.path.join(tmp, "torn")
        proc = subprocess.Popen([IGE, *train_args("ige", out, 2000000)],
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        resume = os.path.join(out, "checkpoint", "resume.bin")
        t0 = time.time()
        while not os.path.exists(resume) and time.time() - t0 < 120 * TIMEOUT_SCALE:
            time.sleep(0.01)
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        data = open(resume, "rb").read()
        with open(resume, "wb") as f:
            f.write(data[: len(data) // 2])
        before = open(os.path.join(out, "metrics.csv")).read()
        p = ige("train", "--resume", out)
        check(p.returncode == 2 and "resume.bin" in p.stderr and "truncated" in p.stderr,
              "torn resume file: " + p.stderr)
        check(open(os.path.join(out, "metrics.csv")).read() == before,
              "a refused resume left metrics.csv as it was")
        # ROMAN: Bullet's worlds are rebuilt at every reset and a resume replays each env's
        # episode, so a run killed after a resume file ends as the unbroken one.
        os.makedirs(os.path.join(tmp, "roman"))
        full, broken = killed_and_resumed("ige", os.path.join(tmp, "roman"), rng, roman_args,
                                          8 * 4 * 10, late=0.3)
        a = metrics_without_times(os.path.join(full, "metrics.csv"))
        b = metrics_without_times(os.path.join(broken, "metrics.csv"))
        check(len(a) == 4, "roman: 3 evaluations in the unbroken run (%d rows)" % len(a))
        check(a == b, "roman: resumed metrics.csv differs:\n%s\n%s" % (a, b))
        wa = open(os.path.join(full, "checkpoint", "policy.json"), "rb").read()
        wb = open(os.path.join(broken, "checkpoint", "policy.json"), "rb").read()
        check(wa == wb, "roman: resumed weights differ from the unbroken run's")
    if failures:
        print("%d failure(s)" % len(failures))
        sys.exit(1)
    print("ok")


if __name__ == "__main__":
    main()
