"""`ige train`, `ige llm`, `ige experiment`, `ige bench train` from the command line.

Usage: test_train_cli.py path/to/ige
"""
import csv
import json
import os
import subprocess
import sys
import tempfile

IGE = sys.argv[1]
HEADER = ["env_steps", "wall_s", "sps", "eval_return", "eval_success", "train_return",
          "intrinsic_mean", "w_i", "llm_queries", "dict_hits", "dict_size", "eval_return_sample",
          "eval_success_sample", "eval_progress", "eval_progress_sample"]


def ige(*args, ok=True):
    p = subprocess.run([IGE, *args], capture_output=True, text=True, timeout=300)
    if ok:
        assert p.returncode == 0, (args, p.returncode, p.stderr)
    return p


def train(out, *extra):
    ige("train", "--scene", "deepsea", "--variant", "paper", "--out", out, "--quiet", *extra)
    return json.load(open(os.path.join(out, "summary.json")))


def metrics(out):
    with open(os.path.join(out, "metrics.csv")) as f:
        rows = list(csv.reader(f))
    assert rows[0] == HEADER, rows[0]
    return rows[1:]


def test_bad_input(tmp):
    cases = [
        (["--method", "magic"], "--method"),
        (["--method", "ige", "--lambda", "-1"], "--lambda"),
        (["--env-steps", "0"], "--env-steps"),
        (["--llm", "gpt"], "--llm"),
        (["--llm-error-rate", "2", "--method", "ige"], "--llm-error-rate"),
        (["--llm-error-model", "coin", "--method", "ige"], "--llm-error-model"),
        (["--llm-jitter", "-0.1", "--method", "ige"], "--llm-jitter"),
        (["--lr", "fast"], "--lr"),
        (["--size", "0"], "--size"),
        (["--variant", "cube"], "--variant"),
        (["--method", "rnd", "--gamma-intrinsic", "2"], "--gamma-intrinsic"),
        (["--method", "ige", "--llm", "replay", "--dictionary", os.path.join(tmp, "none.sqlite")], "--dictionary"),
    ]
    for args, flag in cases:
        out = os.path.join(tmp, "bad")
        p = ige("train", "--scene", "deepsea", "--out", out, "--env-steps", "1000", *args, ok=False)
        assert p.returncode == 2, (args, p.returncode, p.stderr)
        assert flag in p.stderr and len(p.stderr.strip().splitlines()) == 1, (args, p.stderr)
        assert not os.path.exists(os.path.join(out, "summary.json")), args
    p = ige("llm", "stats", "--dictionary", os.path.join(tmp, "nope.sqlite"), ok=False)
    assert p.returncode == 2 and "--dictionary" in p.stderr


def test_outputs_and_threads(tmp):
    a = os.path.join(tmp, "t1")
    b = os.path.join(tmp, "t2")
    common = ["--size", "6", "--method", "ige+count", "--env-steps", "40000", "--envs", "128",
              "--evals", "4", "--seed", "3"]
    sa = train(a, *common, "--threads", "1")
    sb = train(b, *common, "--threads", "2")
    for s in (sa, sb):
        assert s["completed"] is True and s["env_steps"] >= 40000
        for k in ("final_eval_return", "sps_mean", "llm_queries", "dictionary_entries"):
            assert k in s
    ma, mb = metrics(a), metrics(b)
    assert len(ma) == 4
    sample = HEADER.index("eval_success_sample")
    assert all(0.0 <= float(r[sample]) <= 1.0 for r in ma)
    assert sa["final_eval_success_sample"] == float(ma[-1][sample])
    # Partial progress: DeepSea's rows kept on the path / N, at least the success rate
    prog = HEADER.index("eval_progress")
    assert all(float(r[HEADER.index("eval_success")]) <= float(r[prog]) <= 1.0 for r in ma)
    assert sa["final_eval_progress"] == float(ma[-1][prog])
    timed = {HEADER.index(c) for c in ("wall_s", "sps")}
    for ra, rb in zip(ma, mb):
        assert [x for i, x in enumerate(ra) if i not in timed] == \
               [x for i, x in enumerate(rb) if i not in timed], (ra, rb)
    cfg = json.load(open(os.path.join(a, "config.json")))
    assert cfg["train"]["intrinsic"]["method"] == "ige+count" and cfg["train"]["seed"] == 3
    assert os.path.exists(os.path.join(a, "checkpoint", "policy.json"))
    # The resolved config works as a config file.
    c = os.path.join(tmp, "t3")
    sc = train(c, "--size", "6", "--config", os.path.join(a, "config.json"), "--threads", "2")
    assert sc["completed"]
    assert [r[3:] for r in metrics(c)] == [r[3:] for r in ma]
    # --eval-sample false: the sampled columns stay empty, the rest is the same run.
    e = os.path.join(tmp, "t4")
    se = train(e, *common, "--eval-sample", "false")
    assert se["final_eval_return_sample"] is None
    me = metrics(e)
    assert all(r[sample - 1] == "" and r[sample] == "" for r in me), me
    assert [r[3:sample - 1] for r in me] == [r[3:sample - 1] for r in ma]


UPDATE_COLUMNS = ["update", "env_steps", "policy_loss", "value_loss", "value_loss_intrinsic",
                  "entropy", "approx_kl", "clip_fraction", "explained_variance", "learning_rate",
                  "sps", "episodes", "episode_return", "episode_length"]


def test_version_and_updates(tmp):
    # `ige --version` names the build's commit (as git says, when built from a git tree), and
    # config.json and summary.json record it.
    v = ige("--version").stdout.strip()
    assert v.startswith("ige ") and "(commit " in v, v
    commit = v.split("(commit ")[1].rstrip(")")
    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    head = subprocess.run(["git", "-C", root, "rev-parse", "HEAD"], capture_output=True, text=True)
    if head.returncode == 0:
        assert commit.split("-")[0] == head.stdout.strip(), (commit, head.stdout)
    out = os.path.join(tmp, "u")
    s = train(out, "--size", "6", "--method", "ige", "--env-steps", "40000", "--envs", "128",
              "--evals", "2")
    cfg = json.load(open(os.path.join(out, "config.json")))
    assert cfg["ige"]["git_commit"] == commit and s["ige"]["git_commit"] == commit, (cfg["ige"], s)
    # updates.csv: one row per PPO update with CleanRL's diagnostics, by name.
    with open(os.path.join(out, "updates.csv")) as f:
        rows = list(csv.DictReader(f))
    assert list(rows[0].keys()) == UPDATE_COLUMNS, list(rows[0].keys())
    per = 128 * 16  # envs x the rollout steps (trainers/config.hpp)
    assert len(rows) == (40000 + per - 1) // per, len(rows)
    assert [int(r["update"]) for r in rows] == list(range(1, len(rows) + 1))
    for r in rows:
        assert 0 <= float(r["clip_fraction"]) <= 1 and float(r["approx_kl"]) >= -1e-6, r
        assert 0 < float(r["entropy"]) <= 0.6932 and float(r["value_loss"]) >= 0, r
        assert r["value_loss_intrinsic"] == "", r  # one value head
    assert os.path.isfile(os.path.join(out, "checkpoint", "policy.npz"))


def test_method_defaults(tmp):
    # RND trains as Burda et al. 2018 by default: two value heads, the intrinsic return
    # non-episodic at 0.99, advantages 2 : 1; the extrinsic gamma stays the scene's. Flags and
    # config files go over a method's defaults; other methods keep one head.
    def ppo(out):
        return json.load(open(os.path.join(out, "config.json")))["train"]["ppo"]
    common = ["--size", "4", "--env-steps", "2000", "--envs", "16", "--evals", "1"]
    r = os.path.join(tmp, "m-rnd")
    train(r, *common, "--method", "rnd")
    p = ppo(r)
    assert p["intrinsic_head"] is True and p["intrinsic_episodic"] is False, p
    assert p["gamma_intrinsic"] == 0.99 and p["gamma"] == 0.99, p
    assert p["adv_coef_extrinsic"] == 2.0 and p["adv_coef_intrinsic"] == 1.0, p
    critic = json.load(open(os.path.join(r, "checkpoint", "policy.json")))["critic_sizes"]
    assert critic[-1] == 2, critic
    o = os.path.join(tmp, "m-rnd-one")
    train(o, *common, "--method", "rnd", "--intrinsic-head", "false")
    assert ppo(o)["intrinsic_head"] is False
    f = os.path.join(tmp, "m-file")
    train(f, "--size", "4", "--config", os.path.join(r, "config.json"))
    assert ppo(f) == p
    c = os.path.join(tmp, "m-count")
    train(c, *common, "--method", "count")
    assert ppo(c)["intrinsic_head"] is False


def test_dictionary_reuse_and_llm_commands(tmp):
    d = os.path.join(tmp, "shared.sqlite")
    s1 = train(os.path.join(tmp, "d1"), "--size", "8", "--method", "ige", "--env-steps", "30000",
               "--envs", "64", "--dictionary", d)
    assert s1["llm_queries"] > 0
    s2 = train(os.path.join(tmp, "d2"), "--size", "8", "--method", "ige", "--env-steps", "30000",
               "--envs", "64", "--dictionary", d, "--seed", "9")
    st = json.loads(ige("llm", "stats", "--dictionary", d, "--json").stdout)
    assert st["states"] >= s1["dictionary_states"] and st["entries"] == 2 * st["states"]
    # Prefill rates every reachable state; a run on it then asks the rater nothing.
    p = ige("llm", "prefill", "--scene", "deepsea", "--size", "8", "--dictionary", d)
    pf = json.loads(p.stdout)
    assert pf["states_found"] == 8 * 7 // 2
    # One progress line per depth (the last one's count is the total).
    depths = [l for l in p.stderr.splitlines() if l.startswith("llm prefill: depth")]
    assert len(depths) == pf["depth"] and f"{pf['states_found']} states found" in depths[-1], p.stderr
    quiet = ige("llm", "prefill", "--scene", "deepsea", "--size", "8", "--dictionary", d, "--quiet")
    assert quiet.stderr == "", quiet.stderr
    # Agreement with the rules: the exact rater agrees everywhere; the systematic error model at
    # 0.1 misrates a band of 4 or 5 of DeepSea 10's 45 rated cells, graded; with the
    # chain-of-thought prompts half the band, inside the plain prompt's; the states an
    # epsilon-oracle visits are a subset of the walk's.
    ag = ["llm", "agreement", "--scene", "deepsea", "--size", "10", "--json", "--quiet"]
    exact = json.loads(ige(*ag, "--dictionary", os.path.join(tmp, "a0.sqlite")).stdout)
    assert exact["states"] == 45 and exact["argmax_agreement"] == 1 and exact["mean_abs_error"] == 0
    assert exact["error_model"] == "none" and exact["states_differing"] == 0
    sysm = ["--llm-error-model", "systematic", "--llm-error-rate", "0.1"]
    a1 = json.loads(ige(*ag, *sysm, "--dictionary", os.path.join(tmp, "a1.sqlite")).stdout)
    assert a1["states"] == 45 and a1["states_differing"] in (4, 5), a1
    assert a1["error_model"] == "systematic" and a1["by"] == "row" and len(a1["groups"]) == 9
    bad = [g["row"] for g in a1["groups"] if g["states_differing"]]
    assert bad == list(range(bad[0], bad[0] + len(bad))) and len(bad) <= 2, a1  # a band of rows
    a2 = json.loads(ige(*ag, *sysm, "--cot", "--dictionary", os.path.join(tmp, "a2.sqlite")).stdout)
    assert a2["cot"] is True and a2["states_differing"] in (2, 3), a2
    assert set(g["row"] for g in a2["groups"] if g["states_differing"]) <= set(bad)
    a3 = json.loads(ige(*ag, *sysm, "--episodes", "40", "--epsilon", "0.5", "--dictionary",
                        os.path.join(tmp, "a3.sqlite")).stdout)
    assert a3["walk"] == "episodes" and 10 <= a3["states"] <= 45 and a3["states_unrated"] == 0, a3
    s3 = train(os.path.join(tmp, "d3"), "--size", "8", "--method", "ige", "--env-steps", "30000",
               "--envs", "64", "--dictionary", d, "--seed", "11")
    assert s3["llm_queries"] == 0 and s3["dictionary_states"] == 28
    rows = [json.loads(l) for l in ige("llm", "dump", "--dictionary", d, "--json").stdout.splitlines()]
    assert len(rows) == 56 and all({"state", "action", "rating"} <= set(r) for r in rows)
    assert all(r["backend"] == "rules" for r in rows)
    # Replay: the dictionary alone.
    s4 = train(os.path.join(tmp, "d4"), "--size", "8", "--method", "ige", "--llm", "replay",
               "--env-steps", "30000", "--envs", "64", "--dictionary", d)
    assert s4["llm_queries"] == 0 and s4["llm_misses"] == 0
    assert s2["completed"]


def test_llm_policies(tmp):
    s = train(os.path.join(tmp, "p1"), "--size", "10", "--method", "llm-argmax")
    assert s["completed"] and s["final_eval_return"] == 1.0 and s["env_steps"] == 0
    s = train(os.path.join(tmp, "p2"), "--size", "10", "--method", "llm-cot-argmax",
              "--llm-error-rate", "0.5", "--seed", "2")
    assert s["completed"] and s["final_eval_return"] < 1.0  # a wrong state derails the argmax


def check_summary(out, error=("none", "0")):
    """DIR/summary.csv against curves.csv and final.csv: solved seeds (eval_success >= 0.9 from an
    evaluation to the end), mean and population std of the final return, median steps to solve."""
    curves = list(csv.DictReader(open(os.path.join(out, "curves.csv"))))
    finals = list(csv.DictReader(open(os.path.join(out, "final.csv"))))
    summary = list(csv.DictReader(open(os.path.join(out, "summary.csv"))))
    cells = {(r["size"], r["method"], r["lambda"]) for r in finals}
    assert len(summary) == len(cells)
    for row in summary:
        key = (row["size"], row["method"], row["lambda"])
        runs = [r for r in finals if (r["size"], r["method"], r["lambda"]) == key]
        rets = [float(r["final_eval_return"]) for r in runs]
        solved = []
        for r in runs:
            evals = [c for c in curves if (c["size"], c["method"], c["lambda"], c["seed"]) ==
                     key + (r["seed"],)]
            at = None
            for c in evals:
                if float(c["eval_success"]) >= 0.9:
                    at = at if at is not None else int(c["env_steps"])
                else:
                    at = None
            if at is not None:
                solved.append(at)
        assert int(row["seeds"]) == len(runs)
        assert int(row["solved_seeds"]) == len(solved), (row, solved)
        m = sum(rets) / len(rets)
        sd = (sum((x - m) ** 2 for x in rets) / len(rets)) ** 0.5
        assert abs(float(row["final_return_mean"]) - m) < 1e-3, (row, rets)
        assert abs(float(row["final_return_std"]) - sd) < 1e-3, (row, rets)
        if solved:
            solved.sort()
            n = len(solved)
            med = solved[n // 2] if n % 2 else (solved[n // 2 - 1] + solved[n // 2]) // 2
            assert int(row["median_steps_to_solve"]) == med
        else:
            assert row["median_steps_to_solve"] == ""
        # The rater of every row, the bootstrap interval around the mean success, the IQM.
        assert row["rater"] == ("none" if row["method"] in ("rl", "count", "icm", "rnd") else "rules"), row
        if row["rater"] == "rules":
            assert (row["error_model"], row["error_rate"]) == error, row
        else:
            assert row["error_model"] == row["error_rate"] == "", row
        succ = [float(r["final_eval_success"]) for r in runs]
        assert float(row["ci_low"]) <= float(row["final_success_mean"]) + 1e-3, row
        assert float(row["final_success_mean"]) <= float(row["ci_high"]) + 1e-3, row
        assert min(succ) - 1e-3 <= float(row["ci_low"]) and float(row["ci_high"]) <= max(succ) + 1e-3
        assert min(succ) - 1e-3 <= float(row["final_success_iqm"]) <= max(succ) + 1e-3
        prog = [float(r["final_eval_progress"]) for r in runs]
        assert abs(float(row["final_progress_mean"]) - sum(prog) / len(prog)) < 1e-3, row
    md = open(os.path.join(out, "summary.md")).read()
    table = md.split("\n\n")[0].strip("\n").split("\n")  # header, rule, one line per cell
    assert len(table) == len(summary) + 2, md
    # summary.json: the cells again, and each method's solved seeds against rl's (Fisher).
    sj = json.load(open(os.path.join(out, "summary.json")))
    assert len(sj["cells"]) == len(summary)
    others = [r for r in summary if r["method"] != "rl"]
    has_rl = {r["size"] for r in summary if r["method"] == "rl"}
    assert len(sj["comparisons"]) == sum(r["size"] in has_rl for r in others)
    for c in sj["comparisons"]:
        assert c["baseline"] == "rl" and c["test"] == "fisher_exact"
        assert 0 < c["p_two_sided"] <= 1 and 0 < c["p_greater"] <= 1
        if (c["solved_seeds"], c["seeds"]) == (c["baseline_solved_seeds"], c["baseline_seeds"]):
            assert abs(c["p_two_sided"] - 1.0) < 1e-9, c
    if sj["comparisons"]:
        assert "Fisher's exact test" in md


def test_experiment_and_bench(tmp):
    out = os.path.join(tmp, "exp")
    p = ige("experiment", "--scene", "deepsea", "--sizes", "5", "--methods", "rl,ige", "--seeds", "2",
            "--lambdas", "0.01,0.1", "--env-steps", "20000", "--envs", "64", "--evals", "3",
            "--out", out, "--quiet")
    for f in ("returns.png", "lambda_sensitivity.png", "curves.csv", "final.csv"):
        assert os.path.getsize(os.path.join(out, f)) > 0, f
    with open(os.path.join(out, "returns.png"), "rb") as f:
        assert f.read(8) == b"\x89PNG\r\n\x1a\n"
    with open(os.path.join(out, "final.csv")) as f:
        finals = f.read()
    assert len(list(csv.DictReader(finals.splitlines()))) == 2 * 2 * 2
    assert json.loads(p.stdout.strip().splitlines()[-1])["kept"] == 0
    check_summary(out)
    # An LLM policy's rows name the rater and its error model too.
    lout = os.path.join(tmp, "exp-llm")
    ige("experiment", "--scene", "deepsea", "--sizes", "5", "--methods", "rl,llm-argmax", "--seeds",
        "2", "--env-steps", "4096", "--envs", "64", "--evals", "2", "--llm-error-model",
        "systematic", "--llm-error-rate", "0.2", "--out", lout, "--quiet")
    check_summary(lout, ("systematic", "0.2"))
    # Again: every run finished with the same config is kept, the CSVs are the same (another
    # thread count is the same config: it changes no number).
    for gone in ("final.csv", "curves.csv", "returns.png"):
        os.remove(os.path.join(out, gone))
    p = ige("experiment", "--scene", "deepsea", "--sizes", "5", "--methods", "rl,ige", "--seeds", "2",
            "--lambdas", "0.01,0.1", "--env-steps", "20000", "--envs", "64", "--evals", "3",
            "--threads", "1", "--out", out, "--quiet")
    assert json.loads(p.stdout.strip().splitlines()[-1])["kept"] == 8
    with open(os.path.join(out, "final.csv")) as f:
        assert f.read() == finals
    # A run whose summary says it did not finish is trained again.
    s = os.path.join(out, "size5", "rl", "lambda0.01", "seed1", "summary.json")
    with open(s) as f:
        summ = json.load(f)
    summ["completed"] = False
    with open(s, "w") as f:
        json.dump(summ, f)
    p = ige("experiment", "--scene", "deepsea", "--sizes", "5", "--methods", "rl,ige", "--seeds", "2",
            "--lambdas", "0.01,0.1", "--env-steps", "20000", "--envs", "64", "--evals", "3",
            "--out", out, "--quiet")
    assert json.loads(p.stdout.strip().splitlines()[-1])["kept"] == 7
    # Seeds per size: one count per --sizes entry; a list of another length is refused.
    sout = os.path.join(tmp, "sexp")
    p = ige("experiment", "--scene", "deepsea", "--sizes", "4,5", "--methods", "rl", "--seeds", "1,2",
            "--env-steps", "8000", "--envs", "64", "--evals", "2", "--out", sout, "--quiet")
    finals = list(csv.DictReader(open(os.path.join(sout, "final.csv"))))
    assert [(r["size"], r["seed"]) for r in finals] == [("4", "1"), ("5", "1"), ("5", "2")], finals
    check_summary(sout)
    for bad in ("1,2,3", "0", "many"):
        p = ige("experiment", "--scene", "deepsea", "--sizes", "4,5", "--seeds", bad, "--out", sout,
                "--quiet", ok=False)
        assert p.returncode == 2 and "--seeds" in p.stderr, (bad, p.stderr)
    # Env steps per size: each run trains its own size's budget (and the same runs are kept).
    zout = os.path.join(tmp, "zexp")
    p = ige("experiment", "--scene", "deepsea", "--sizes", "4,5", "--methods", "rl", "--seeds", "1",
            "--size-steps", "8000,16000", "--envs", "64", "--evals", "2", "--out", zout, "--quiet")
    steps = {r["size"]: int(r["env_steps"]) for r in csv.DictReader(open(os.path.join(zout, "final.csv")))}
    assert 8000 <= steps["4"] < 12000 and 16000 <= steps["5"] < 20000, steps
    for bad in (["--size-steps", "8000"], ["--size-steps", "8000,x"], ["--size-steps", "8000,0"],
                ["--size-steps", "8000,9000", "--env-steps", "9000"]):
        p = ige("experiment", "--scene", "deepsea", "--sizes", "4,5", *bad, "--out", zout, "--quiet",
                ok=False)
        assert p.returncode == 2 and "--size-steps" in p.stderr, (bad, p.stderr)
    # The scene's --size names a one-size grid (not overridden by --sizes' default); both: refused.
    one = os.path.join(tmp, "oexp")
    p = ige("experiment", "--scene", "deepsea", "--size", "4", "--methods", "rl", "--seeds", "1",
            "--env-steps", "4096", "--envs", "64", "--evals", "1", "--out", one, "--quiet")
    assert [r["size"] for r in csv.DictReader(open(os.path.join(one, "final.csv")))] == ["4"]
    p = ige("experiment", "--scene", "deepsea", "--size", "4", "--sizes", "5", "--out", one,
            "--quiet", ok=False)
    assert p.returncode == 2 and "--sizes" in p.stderr, p.stderr
    # ROMAN: one panel, the case; --sizes is refused.
    rout = os.path.join(tmp, "rexp")
    p = ige("experiment", "--scene", "roman", "--case", "1", "--methods", "rl", "--seeds", "1",
            "--arm", "kinematic", "--perception", "truth", "--episode-s", "8", "--env-steps", "64",
            "--envs", "4", "--eval-envs", "2", "--evals", "1", "--rollout-steps", "16",
            "--out", rout, "--quiet")
    with open(os.path.join(rout, "final.csv")) as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 1 and rows[0]["size"] == "case1", rows
    run_dir = os.path.join(rout, "case1", "rl", "lambdadefault", "seed1")
    assert os.path.isfile(os.path.join(run_dir, "summary.json"))
    # The same command keeps the run; a run of an older revision of the scene's model is trained
    # again (its config.json rewritten with today's revision).
    rargs = ["experiment", "--scene", "roman", "--case", "1", "--methods", "rl", "--seeds", "1",
             "--arm", "kinematic", "--perception", "truth", "--episode-s", "8", "--env-steps", "64",
             "--envs", "4", "--eval-envs", "2", "--evals", "1", "--rollout-steps", "16",
             "--out", rout]
    p = ige(*rargs)
    assert "finished before, kept" in p.stderr, p.stderr
    cfg_path = os.path.join(run_dir, "config.json")
    cfg = json.load(open(cfg_path))
    revision = cfg["scene_revision"]
    assert revision != "", cfg
    cfg["scene_revision"] = "0"
    json.dump(cfg, open(cfg_path, "w"))
    p = ige(*rargs)
    assert "finished before, kept" not in p.stderr, p.stderr
    assert json.load(open(cfg_path))["scene_revision"] == revision
    # Revision 5 differs from 6 in more than defaults (a reset kept Bullet's contact caches),
    # so its runs and those before it are trained again whatever the flags.
    for old, extra, kept in (("5", [], False), ("3", ["--static-contacts", "true"], False),
                             ("2", ["--static-contacts", "true", "--physics-hz", "1000"], False),
                             ("99", [], False)):  # a later revision's run: never kept
        p = ige(*(rargs + extra))  # a run of today's revision with these flags
        cfg = json.load(open(cfg_path))
        cfg["scene_revision"] = old
        cfg["scene_args"].pop("static-contacts", None)
        cfg["scene_args"].pop("physics-hz", None)
        json.dump(cfg, open(cfg_path, "w"))
        p = ige(*(rargs + extra))
        assert ("finished before, kept" in p.stderr) == kept, (old, extra, p.stderr)
        assert json.load(open(cfg_path))["scene_revision"] == (old if kept else revision)
    ige(*rargs)  # back to a run of the default flags
    # A run evaluates with the defaults of its own revision: the fast model's physics rate was
    # 1000 Hz before revision 3 (400 Hz since), its furniture met the table before revision 4; a
    # flag given still wins.
    def eval_args(*extra):
        p = ige("eval", "--policy", "checkpoint", "--checkpoint", run_dir, "--episodes", "1",
                "--json", *extra)
        return json.loads(p.stdout.splitlines()[-1])["scene_args"]
    now = eval_args()
    assert not {"physics-hz", "camera-px", "static-contacts"} & set(now), now
    cfg = json.load(open(cfg_path))
    for old in ("3", "2", ""):
        cfg["scene_revision"] = old
        json.dump(cfg, open(cfg_path, "w"))
        then = eval_args()
        assert then.get("physics-hz") == (None if old == "3" else "1000"), (old, then)
        assert then.get("static-contacts") == "true", then
        assert eval_args("--physics-hz", "500").get("physics-hz") == "500", eval_args()
        assert eval_args("--static-contacts", "false").get("static-contacts") == "false", eval_args()
    cfg["scene_revision"] = revision
    json.dump(cfg, open(cfg_path, "w"))
    p = ige("experiment", "--scene", "roman", "--sizes", "8", "--out", rout, "--quiet", ok=False)
    assert p.returncode == 2 and "--sizes" in p.stderr, p.stderr
    row = json.loads(ige("bench", "train", "--scene", "deepsea", "--size", "8", "--envs", "64",
                         "--threads", "1", "--env-steps", "20000", "--method", "ige").stdout)
    assert row["env_steps_per_s"] > 0 and row["env_steps"] >= 20000
    shares = row["share"]
    assert abs(sum(shares.values()) - 1.0) < 1e-6 and shares["update"] > 0
    # bsuite's one-hot rows, against the dense rows in the same process.
    row = json.loads(ige("bench", "train", "--scene", "deepsea", "--variant", "bsuite", "--size",
                         "20", "--envs", "64", "--threads", "1", "--env-steps", "8192",
                         "--against-dense").stdout)
    assert row["one_hot_rows"] is True and row["dense_steps_per_s"] > 0, row
    assert abs(row["compact_over_dense"] - row["env_steps_per_s"] / row["dense_steps_per_s"]) < 1e-9


if __name__ == "__main__":
    with tempfile.TemporaryDirectory() as tmp:
        test_bad_input(tmp)
        test_outputs_and_threads(tmp)
        test_version_and_updates(tmp)
        test_method_defaults(tmp)
        test_dictionary_reuse_and_llm_commands(tmp)
        test_llm_policies(tmp)
        test_experiment_and_bench(tmp)
    print("ok")
