"""`ige eval --policy checkpoint`: a trained run's model, sampled or greedy, on its own scene and
flags; the same numbers on 1 and 2 threads; a run of another scene or setup is refused (exit 2,
one line naming the mismatch).

Usage: test_eval_checkpoint.py path/to/ige
"""
import json
import os
import subprocess
import sys
import tempfile

IGE = sys.argv[1]
failures = []


def check(cond, msg):
    if not cond:
        failures.append(msg)
        print("FAIL:", msg)


def ige(*args):
    return subprocess.run([IGE, *args], capture_output=True, text=True, timeout=300)


def row(*args):
    p = ige("eval", *args, "--json")
    check(p.returncode == 0, f"{args}: exit {p.returncode}: {p.stderr.strip()}")
    lines = [l for l in p.stdout.splitlines() if l.strip()]
    return json.loads(lines[-1]) if p.returncode == 0 and lines else {}


def refused(args, *words):
    p = ige("eval", *args)
    check(p.returncode == 2, f"{args}: exit 2, got {p.returncode} ({p.stderr.strip()})")
    err = p.stderr.strip()
    check(len(err.splitlines()) == 1, f"{args}: one line on stderr: {err!r}")
    for w in words:
        check(w in err, f"{args}: the message names {w!r}: {err!r}")
    check(p.stdout == "", f"{args}: nothing on stdout")


with tempfile.TemporaryDirectory() as tmp:
    run = os.path.join(tmp, "ds8")
    p = ige("train", "--scene", "deepsea", "--size", "8", "--env-steps", "40000", "--envs", "256",
            "--evals", "2", "--seed", "2", "--out", run, "--quiet")
    check(p.returncode == 0, f"train: exit {p.returncode}: {p.stderr.strip()}")

    # Sampled (the default): the same row on 1 and 2 threads; the scene and --size come from
    # the run. Another seed gives other episodes (so the comparison can see a difference).
    common = ["--policy", "checkpoint", "--checkpoint", run, "--episodes", "96", "--envs", "16"]
    a = row(*common, "--threads", "1")
    b = row(*common, "--threads", "2")
    check(a == b and a != {}, f"threads 1 and 2 give the same row: {a} vs {b}")
    check(a.get("scene") == "deepsea" and a.get("variant") == "paper", f"the run's scene: {a}")
    check(a.get("checkpoint") == run and a.get("greedy") is False, f"checkpoint, greedy: {a}")
    check(a.get("episodes") == 96 and a.get("method") == "rl", f"episodes, method: {a}")
    check(0 < a.get("success_rate", 0) < 1, f"a partly trained policy, sampled: {a}")
    c = row(*common, "--threads", "2", "--seed", "1")
    check(c.get("mean_return") != a.get("mean_return"), f"another seed, other episodes: {a} {c}")

    # Greedy: argmax actions, the same every episode on DeepSea's fixed start.
    g1 = row(*common, "--greedy", "--threads", "1")
    g2 = row(*common[:-2], "--greedy", "--threads", "2", "--envs", "5")
    check(g1.get("greedy") is True, f"greedy field: {g1}")
    check(g1.get("success_rate") in (0.0, 1.0) and g1.get("success_rate") == g2.get("success_rate"),
          f"greedy is deterministic: {g1} {g2}")

    # Given flags override the run's: the same model on another DeepSea size (same spaces).
    check(a.get("scene_args") == {"size": "8"}, f"the run's scene flags: {a}")
    s = row(*common, "--scene", "deepsea", "--size", "9")
    check(s.get("scene_args") == {"size": "9"} and s.get("mean_decisions") == 8.0,
          f"--size 9 reaches the env: {s}")

    # `ige rollout --policy checkpoint`: one episode of the model, one row per step; greedy is
    # the same every time on DeepSea's fixed start; a model of another scene is refused.
    def rollout(*args):
        p = ige("rollout", "--scene", "deepsea", "--size", "8", "--policy", "checkpoint",
                "--checkpoint", run, "--json", *args)
        check(p.returncode == 0, f"rollout {args}: exit {p.returncode}: {p.stderr.strip()}")
        return [json.loads(l) for l in p.stdout.splitlines() if l.strip()]
    r1, r2 = rollout("--greedy"), rollout("--greedy")
    check(len(r1) == 7 and all(r["episode"] == 0 for r in r1), f"one 7-step episode: {r1}")
    check(r1 == r2 and (r1[-1]["terminated"] or r1[-1]["truncated"]), f"greedy rollout: {r1}")
    p = ige("rollout", "--scene", "roman", "--policy", "checkpoint", "--checkpoint", run)
    check(p.returncode == 2 and "roman" in p.stderr, f"rollout on roman: {p.stderr}")
    # --probe: the model's probabilities on each decision's observation; its greedy actions are
    # their argmax, whichever policy plays (here: the oracle's path).
    probed = rollout("--greedy", "--probe", run)
    check(all(len(r["probe"]) == 2 and abs(sum(r["probe"]) - 1) < 1e-5 for r in probed),
          f"probe rows: {probed}")
    check([r["action"] for r in probed] ==
          [max(range(2), key=lambda k: r["probe"][k]) for r in probed], f"probe argmax: {probed}")
    p = ige("rollout", "--scene", "deepsea", "--size", "8", "--policy", "oracle", "--json",
            "--probe", run)
    check(p.returncode == 0 and all("probe" in json.loads(l) for l in p.stdout.splitlines()),
          f"oracle rollout with --probe: {p.stderr}")
    p = ige("rollout", "--scene", "roman", "--policy", "oracle", "--probe", run)
    check(p.returncode == 2 and "deepsea" in p.stderr, f"probe of another scene: {p.stderr}")

    # Refusals: another scene, another setup, missing or bad arguments.
    refused(["--scene", "roman", "--policy", "checkpoint", "--checkpoint", run],
            "--scene roman", "deepsea")
    refused(["--scene", "deepsea", "--variant", "bsuite", "--policy", "checkpoint",
             "--checkpoint", run], "observation values")
    refused(["--policy", "checkpoint"], "--checkpoint")
    refused(["--policy", "checkpoint", "--checkpoint", os.path.join(tmp, "none")], "--checkpoint")
    refused(["--scene", "roman", "--policy", "oracle", "--greedy"], "--greedy")
    refused(["--scene", "roman", "--policy", "oracle", "--checkpoint", run], "--checkpoint")

if failures:
    print(f"{len(failures)} failure(s)")
    sys.exit(1)
print("ok")
