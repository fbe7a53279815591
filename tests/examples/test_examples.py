"""examples/ run as a user runs them, each with a small budget, and their output checked.

- ppo_deepsea.py (PyTorch): with its defaults it trains DeepSea 8 (the training episodes' success
  rises) and prints greedy_success_rate=1.000.
- rater_server.py: started on a free loopback port; a short `ige train --llm openai --llm-url ...`
  against it completes with llm_queries > 0 and no failures, its dictionary holds the server's
  ratings, the server counted as many requests; the train command in its header names only
  flags `ige train --help` knows.
- roman.sh: with tiny budgets it trains, evaluates (a JSON row with success_rate) and films (PNG
  frames) a ROMAN run into OUT, with a checkpoint there.

Without PyTorch (or the ige module) the other examples still run; then the script prints
"SKIP: ..." and exits 77, which ctest shows as skipped (SKIP_RETURN_CODE 77), unless something
else failed (exit 1).

Usage: test_examples.py path/to/ige BUILD_PYTHON_DIR
"""
import importlib.util
import json
import os
import re
import subprocess
import sys
import tempfile
import time

IGE, PYDIR = os.path.abspath(sys.argv[1]), os.path.abspath(sys.argv[2])
ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
EXAMPLES = os.path.join(ROOT, "examples")
SCALE = float(os.environ.get("IGE_TEST_TIMEOUT_SCALE") or 1)
failures, skips = [], []


def check(cond, msg):
    if not cond:
        failures.append(msg)
        print("FAIL:", msg, flush=True)
    return cond


def run(cmd, timeout, env=None, **kw):
    t0 = time.time()
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout * SCALE,
                       env=dict(os.environ, **(env or {})), **kw)
    print("  %.1f s: %s (exit %d)" % (time.time() - t0, " ".join(cmd[:3]), p.returncode),
          flush=True)
    return p


def show(p, lines=15):
    tail = (p.stdout + p.stderr).splitlines()[-lines:]
    return "\n".join("    " + s for s in tail)


def test_ppo():
    print("ppo_deepsea.py", flush=True)
    if importlib.util.find_spec("torch") is None:
        skips.append("ppo_deepsea.py: PyTorch is not installed for %s (Debian: apt-get install "
                     "python3-torch; scripts/setup.sh installs it)" % sys.executable)
        return
    if subprocess.run([sys.executable, "-c", "import ige"], env=dict(os.environ, PYTHONPATH=PYDIR),
                      capture_output=True).returncode != 0:
        skips.append("ppo_deepsea.py: the ige Python module is not built in %s (it needs "
                     "pybind11-dev)" % PYDIR)
        return
    p = run([sys.executable, os.path.join(EXAMPLES, "ppo_deepsea.py")], 300,
            env={"PYTHONPATH": PYDIR})
    if not check(p.returncode == 0, "ppo_deepsea.py exited %d:\n%s" % (p.returncode, show(p))):
        return
    # The progress lines: the training episodes' success rate, first and last.
    rates = [float(x) for x in re.findall(r"^update=\d+ .* success=([0-9.]+) ", p.stdout, re.M)]
    check(len(rates) >= 2, "ppo_deepsea.py printed %d progress lines:\n%s" % (len(rates), show(p)))
    if len(rates) >= 2:
        check(rates[0] < rates[-1] and rates[-1] > 0.9,
              "ppo_deepsea.py: training success %s -> %s, not a climb" % (rates[0], rates[-1]))
    m = re.search(r"^greedy_success_rate=([0-9.]+) over (\d+) episodes", p.stdout, re.M)
    if check(m is not None, "ppo_deepsea.py printed no greedy_success_rate:\n" + show(p)):
        # Seed 1 with the defaults (30 seeds of 30 solved when they were chosen).
        check(float(m.group(1)) == 1.0, "ppo_deepsea.py: greedy success " + m.group(1))


def header_train_flags(path):
    """The --flags of the `ige train` command in a file's header (its docstring)."""
    text = open(path).read().split('"""')[1]
    cmd = text[text.index("build/ige train"):]
    cmd = cmd[:cmd.index("\n\n")].replace("\\\n", " ")
    return re.findall(r"(?<!\S)(--[a-z][a-z0-9-]*)", cmd)


def test_rater_server(tmp):
    print("rater_server.py", flush=True)
    server = os.path.join(EXAMPLES, "rater_server.py")
    # The documented command names real flags (and none of the scene's that deepsea lacks).
    flags = header_train_flags(server)
    helptext = run([IGE, "train", "--scene", "deepsea", "--help"], 60).stdout
    check("--llm-url" in flags and "--llm-model" in flags, "rater_server.py's header: %s" % flags)
    for f in flags:
        check(re.search(r"^\s+%s\b" % re.escape(f), helptext, re.M) is not None,
              "rater_server.py's header names %s, which `ige train --help` does not list" % f)

    srv = subprocess.Popen([sys.executable, server, "--port", "0", "--quiet"],
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        line = srv.stdout.readline()
        m = re.match(r"listening on (http://127\.0\.0\.1:\d+/v1)$", line.strip())
        if not check(m is not None, "rater_server.py's first line: %r (%s)" %
                     (line, srv.stderr.read() if srv.poll() is not None else "running")):
            return
        out = os.path.join(tmp, "rater-run")
        p = run([IGE, "train", "--scene", "deepsea", "--size", "8", "--method", "ige",
                 "--llm", "openai", "--llm-url", m.group(1), "--llm-model", "local",
                 "--env-steps", "20000", "--envs", "64", "--evals", "2", "--eval-envs", "8",
                 "--quiet", "--out", out], 300, env={"OPENAI_API_KEY": "local"})
        if not check(p.returncode == 0, "ige train against rater_server.py exited %d:\n%s" %
                     (p.returncode, show(p))):
            return
    finally:
        srv.terminate()
        rest, err = srv.communicate(timeout=30)
    summary = json.load(open(os.path.join(out, "summary.json")))
    check(summary.get("completed") is True, "summary: " + json.dumps(summary))
    check(summary.get("llm_queries", 0) > 0, "llm_queries: %s" % summary.get("llm_queries"))
    check(summary.get("llm_failures") == 0, "llm_failures: %s" % summary.get("llm_failures"))
    n = re.search(r"answered (\d+) rating requests", rest)
    check(n is not None and int(n.group(1)) == summary.get("llm_queries"),
          "rater_server.py's count %r against llm_queries %s (stderr %s)" %
          (rest, summary.get("llm_queries"), err[-500:]))
    dictionary = os.path.join(out, "dictionary.sqlite")
    stats = json.loads(run([IGE, "llm", "stats", "--dictionary", dictionary, "--json"], 60).stdout)
    check(stats["entries"] > 0 and stats["backends"] == ["openai"], "llm stats: %s" % stats)
    rows = [json.loads(r) for r in
            run([IGE, "llm", "dump", "--dictionary", dictionary, "--json"], 60).stdout.splitlines()]
    check(all(r["model"] == "local/t0.7" for r in rows), "models: %s" % {r["model"] for r in rows})
    # The stand-in's DeepSea rule at the start cell: down-right 1, down 0.
    start = {r["action"]: r["rating"] for r in rows if "Agent position: x=0, y=0." in r["state"]}
    check(start == {"down": 0.0, "down-right": 1.0}, "ratings of the start state: %s" % start)


def test_roman(tmp):
    print("roman.sh", flush=True)
    out = os.path.join(tmp, "roman")
    budget = {"IGE": IGE, "OUT": out, "ENVS": "8", "ENV_STEPS": "256", "EVALS": "1",
              "EVAL_ENVS": "2", "EPISODES": "1", "WIDTH": "64", "HEIGHT": "48", "EVERY": "8000"}
    p = run(["bash", os.path.join(EXAMPLES, "roman.sh")], 300, env=budget, cwd=ROOT)
    if not check(p.returncode == 0, "roman.sh exited %d:\n%s" % (p.returncode, show(p))):
        return
    check(os.path.isfile(os.path.join(out, "checkpoint", "policy.json")), "no checkpoint in " + out)
    summary = json.load(open(os.path.join(out, "summary.json")))
    check(summary.get("completed") is True and summary.get("env_steps") == 256,
          "summary: " + json.dumps(summary))
    # ige eval's JSON row, printed and kept in OUT/eval.json.
    check('"success_rate":' in p.stdout, "roman.sh printed no success_rate:\n" + show(p))
    row = json.load(open(os.path.join(out, "eval.json")))
    check(0.0 <= row["success_rate"] <= 1.0 and row["episodes"] == 1 and row["arm"] == "kinematic",
          "eval: %s" % row)
    frames = sorted(f for f in os.listdir(os.path.join(out, "frames")) if f.endswith(".png"))
    check(len(frames) >= 2 and frames[0] == "ep000_t000000.png", "frames: %s" % frames[:5])
    with open(os.path.join(out, "frames", frames[-1]), "rb") as f:
        check(f.read(8) == b"\x89PNG\r\n\x1a\n", "not a PNG: " + frames[-1])


if __name__ == "__main__":
    with tempfile.TemporaryDirectory(prefix="ige-test-examples-") as tmp:
        test_rater_server(tmp)
        test_roman(tmp)
        test_ppo()
    if failures:
        print("%d failure(s)" % len(failures))
        sys.exit(1)
    if skips:
        for s in skips:
            print("SKIP:", s)
        sys.exit(77)
    print("ok")
