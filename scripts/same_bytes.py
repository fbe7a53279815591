#!/usr/bin/python3
"""Fixed-seed outputs of `ige`, with wall times removed, to show that a refactor changed no result.

    scripts/same_bytes.py --ige build/ige --out /tmp/ref            # record
    scripts/same_bytes.py --ige build/ige --out /tmp/new --compare /tmp/ref

Each case trains (or evaluates) a short run and keeps metrics.csv and updates.csv without their
time columns (wall_s, sps), summary.json without wall_s / sps_mean / time_share / the git commit,
the policy's bytes (checkpoint/policy.json) and `ige eval --json`'s numbers. The cases cover
DeepSea (paper and bsuite, the one-hot fast path, every intrinsic method, the error models,
1 and 2 threads) and ROMAN (both arms, camera perception, an error model). --compare exits 1 and
names every file that differs. Takes about two minutes on 2 cores.
"""
import argparse
import csv
import io
import json
import os
import shutil
import subprocess
import sys

DS = ["--scene", "deepsea"]
RO = ["--scene", "roman"]

# name -> (command, args); train runs write a folder, eval runs print one JSON row.
CASES = [
    ("ds-paper10-ige", "train", DS + ["--size", "10", "--method", "ige", "--envs", "64",
                                       "--env-steps", "20000", "--evals", "3"]),
    ("ds-paper10-rl-t1", "train", DS + ["--size", "10", "--method", "rl", "--envs", "64",
                                         "--env-steps", "20000", "--evals", "3", "--threads", "1"]),
    ("ds-bsuite20-ige", "train", DS + ["--variant", "bsuite", "--size", "20", "--method", "ige",
                                        "--envs", "64", "--env-steps", "20000", "--evals", "3"]),
    ("ds-bsuite64-ige-hot", "train", DS + ["--variant", "bsuite", "--size", "64", "--method", "ige",
                                            "--envs", "256", "--env-steps", "60000", "--evals", "2",
                                            "--llm-error-rate", "0.1"]),
    ("ds-bsuite64-ige-sys", "train", DS + ["--variant", "bsuite", "--size", "64", "--method", "ige",
                                            "--envs", "256", "--env-steps", "30000", "--evals", "2",
                                            "--llm-error-rate", "0.1", "--llm-error-model", "systematic"]),
    ("ds-bsuite16-count", "train", DS + ["--variant", "bsuite", "--size", "16", "--method", "count",
                                          "--envs", "64", "--env-steps", "20000", "--evals", "2"]),
    ("ds-bsuite16-icm", "train", DS + ["--variant", "bsuite", "--size", "16", "--method", "icm",
                                        "--envs", "64", "--env-steps", "20000", "--evals", "2"]),
    ("ds-bsuite16-rnd", "train", DS + ["--variant", "bsuite", "--size", "16", "--method", "rnd",
                                        "--envs", "64", "--env-steps", "20000", "--evals", "2"]),
    ("ds-bsuite16-ige+rnd-all", "train", DS + ["--variant", "bsuite", "--size", "16", "--method",
                                                "ige+rnd", "--decay-intrinsic", "all", "--envs", "64",
                                                "--env-steps", "20000", "--evals", "2"]),
    ("ds-bsuite16-ige+icm", "train", DS + ["--variant", "bsuite", "--size", "16", "--method",
                                            "ige+icm", "--envs", "64", "--env-steps", "20000",
                                            "--evals", "2"]),
    ("ro-kin-c3-ige", "train", RO + ["--case", "3", "--method", "ige", "--envs", "16",
                                      "--env-steps", "1024", "--evals", "2", "--eval-envs", "8"]),
    ("ro-kin-c7-count-t1", "train", RO + ["--case", "7", "--method", "count", "--count-hash",
                                           "simhash", "--envs", "16", "--env-steps", "512",
                                           "--evals", "1", "--eval-envs", "4", "--threads", "1"]),
    ("ro-kin-c7-ige-err", "train", RO + ["--case", "7", "--method", "ige", "--llm-error-rate", "0.2",
                                          "--envs", "16", "--env-steps", "512", "--evals", "1",
                                          "--eval-envs", "4", "--perception", "camera"]),
    ("ro-dyn-c1-ige", "train", RO + ["--case", "1", "--arm", "dynamic", "--method", "ige",
                                      "--envs", "4", "--env-steps", "32", "--evals", "1",
                                      "--eval-envs", "2"]),
    ("ro-kin-eval-eps", "eval", RO + ["--case", "7", "--policy", "oracle", "--epsilon", "0.3",
                                       "--episodes", "8", "--noise-cm", "1"]),
    ("ro-dyn-eval-oracle", "eval", RO + ["--case", "2", "--arm", "dynamic", "--policy", "oracle",
                                          "--episodes", "2"]),
    ("ds-eval-random", "eval", DS + ["--variant", "bsuite", "--size", "32", "--policy", "random",
                                      "--episodes", "64"]),
]

TIME_COLUMNS = {"wall_s", "sps"}
SUMMARY_DROP = {"wall_s", "sps_mean", "time_share", "ige", "checkpoint", "dictionary"}


def strip_csv(path):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    keep = [i for i, name in enumerate(rows[0]) if name not in TIME_COLUMNS]
    out = io.StringIO()
    w = csv.writer(out, lineterminator="\n")
    for row in rows:
        w.writerow([row[i] for i in keep if i < len(row)])
    return out.getvalue()


def record(ige, out):
    os.makedirs(out, exist_ok=True)
    for name, cmd, args in CASES:
        if cmd == "train":
            run = os.path.join(out, "run-" + name)
            shutil.rmtree(run, ignore_errors=True)
            subprocess.run([ige, "train", *args, "--quiet", "--out", run], check=True,
                           capture_output=True)
            files = {
                "metrics.csv": strip_csv(os.path.join(run, "metrics.csv")),
                "updates.csv": strip_csv(os.path.join(run, "updates.csv")),
            }
            with open(os.path.join(run, "summary.json")) as f:
                summary = {k: v for k, v in json.load(f).items() if k not in SUMMARY_DROP}
            files["summary.json"] = json.dumps(summary, indent=1, sort_keys=True) + "\n"
            with open(os.path.join(run, "checkpoint", "policy.json")) as f:
                files["policy.json"] = f.read()
            shutil.rmtree(run)
        else:
            res = subprocess.run([ige, "eval", *args, "--json", "--quiet"], check=True,
                                 capture_output=True, text=True)
            row = {k: v for k, v in json.loads(res.stdout).items()
                   if k not in {"wall_s", "decisions_per_s", "sps"}}
            files = {"eval.json": json.dumps(row, indent=1, sort_keys=True) + "\n"}
        case_dir = os.path.join(out, name)
        os.makedirs(case_dir, exist_ok=True)
        for fname, text in files.items():
            with open(os.path.join(case_dir, fname), "w") as f:
                f.write(text)
        print(f"{name}: recorded", flush=True)


def compare(a, b):
    differ = []
    for name, _, _ in CASES:
        da, db = os.path.join(a, name), os.path.join(b, name)
        for fname in sorted(set(os.listdir(da)) | set(os.listdir(db))):
            pa, pb = os.path.join(da, fname), os.path.join(db, fname)
            if not (os.path.exists(pa) and os.path.exists(pb)):
                differ.append(f"{name}/{fname} (missing on one side)")
                continue
            with open(pa) as fa, open(pb) as fb:
                if fa.read() != fb.read():
                    differ.append(f"{name}/{fname}")
    return differ


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--ige", default="build/ige")
    p.add_argument("--out", required=True)
    p.add_argument("--compare", help="a folder recorded before; exit 1 if any file differs")
    a = p.parse_args()
    record(os.path.abspath(a.ige), a.out)
    if a.compare:
        differ = compare(a.compare, a.out)
        if differ:
            print("differ:", *differ, sep="\n  ")
            sys.exit(1)
        print(f"same bytes: {len(CASES)} cases")


if __name__ == "__main__":
    main()
