"""`mpirun -np 2 ige ...` against one process: a split training run ends with one process's
metrics.csv (times aside) and weights (DeepSea with IGE and RND, IGE in bsuite's variant, and a
short ROMAN run), also when killed after its resume files (one per rank) and resumed on 2
ranks; the two ranks ask the rater once per state (the dictionary's query count);
`ige robustness` and `ige experiment` spread over the ranks write the same CSVs; bad splits are refused with exit 2.

Usage: test_mpi.py path/to/ige path/to/mpiexec   (registered only for builds with MPI)
"""
import json
import os
import signal
import subprocess
import sys
import tempfile
import time

IGE, MPIEXEC = sys.argv[1], sys.argv[2]
failures = []
ENV = dict(os.environ)
if os.geteuid() == 0:  # Open MPI refuses root unless told
    ENV.update(OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1")
# In an ASan build (scripts/sanitize.sh) the ranks check memory errors but not leaks: Open MPI
# unloads its plugins at MPI_Finalize, and LeakSanitizer cannot name (or suppress) what they
# kept. The split env's own code is leak-checked in one process (tests/scenes/deepsea,
# "DistributedVecEnv over one rank").
MPI_ENV = dict(ENV, ASAN_OPTIONS=":".join(filter(None, [ENV.get("ASAN_OPTIONS"), "detect_leaks=0"])))


def check(cond, msg):
    if not cond:
        failures.append(msg)
        print("FAIL:", msg)


def run(*args, ranks=0, timeout=600):
    cmd = ([MPIEXEC, "-np", str(ranks), "--oversubscribe"] if ranks else []) + [IGE, *args]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout,
                          env=MPI_ENV if ranks else ENV)


def metrics_without_times(path):
    with open(path) as f:
        return [",".join([r.split(",")[0]] + r.split(",")[3:]) for r in f.read().splitlines()]


def read(path):
    with open(path, "rb") as f:
        return f.read()


def same_training(name, args, tmp):
    """One process (2 threads) against 2 ranks (1 thread each) with the same total envs."""
    one, two = os.path.join(tmp, name + "-1"), os.path.join(tmp, name + "-2")
    a = run("train", *args, "--threads", "2", "--quiet", "--out", one)
    b = run("train", *args, "--threads", "1", "--quiet", "--out", two, ranks=2)
    check(a.returncode == 0, f"{name}: one process: {a.stderr[-600:]}")
    check(b.returncode == 0, f"{name}: 2 ranks: {b.stderr[-600:]}")
    if a.returncode or b.returncode:
        return None, None
    ma, mb = metrics_without_times(one + "/metrics.csv"), metrics_without_times(two + "/metrics.csv")
    check(len(ma) >= 3 and ma == mb, f"{name}: metrics.csv differs:\n{ma}\n{mb}")
    check(read(one + "/checkpoint/policy.json") == read(two + "/checkpoint/policy.json"),
          f"{name}: the weights differ")
    sa, sb = json.loads(a.stdout.splitlines()[-1]), json.loads(b.stdout.splitlines()[-1])
    check(sb.get("mpi", {}).get("ranks") == 2 and sb["mpi"]["bytes_sent_rank0"] > 0,
          f"{name}: the summary's mpi figures: {sb.get('mpi')}")
    check(b.stdout.count('"completed"') == 1, f"{name}: only rank 0 prints the summary")
    return sa, sb


with tempfile.TemporaryDirectory() as tmp:
    deepsea = ["--scene", "deepsea", "--size", "10", "--env-steps", "40000", "--envs", "100",
               "--eval-envs", "9", "--evals", "4", "--seed", "3"]
    # IGE: the rater on rank 0 answers both ranks; every state asked once.
    sa, sb = same_training("ige", deepsea + ["--method", "ige"], tmp)
    if sb:
        check(sb["llm_queries"] == sa["llm_queries"] == sb["dictionary_states"] > 0,
              f"ige: queries {sb['llm_queries']} (one process {sa['llm_queries']}) for "
              f"{sb['dictionary_states']} states")
        st = run("llm", "stats", "--dictionary", os.path.join(tmp, "ige-2", "dictionary.sqlite"),
                 "--json")
        check(st.returncode == 0 and json.loads(st.stdout)["states"] == sb["dictionary_states"],
              f"ige: the dictionary file holds every state once: {st.stdout} {st.stderr}")
    same_training("rnd", deepsea + ["--method", "rnd"], tmp)
    # bsuite's per-cell mapping: each rank's cells name the index of "right" (named_actions).
    same_training("ige-bsuite", deepsea + ["--method", "ige", "--variant", "bsuite"], tmp)
    roman = ["--scene", "roman", "--arm", "kinematic", "--case", "1", "--episode-s", "6",
             "--method", "ige+count", "--env-steps", "256", "--envs", "8", "--eval-envs", "4",
             "--evals", "2", "--seed", "2"]
    same_training("roman", roman, tmp)

    # A split run killed after its first resume files (one per rank), resumed on 2 ranks, ends
    # with one process's files; without mpirun the resume is refused, naming the command.
    # Short rollouts: 50 updates, so the kill lands well before the end.
    killed, unbroken = os.path.join(tmp, "killed"), os.path.join(tmp, "unbroken")
    args = ["train", *deepsea, "--method", "ige", "--rollout-steps", "8", "--checkpoint-every",
            "1", "--threads", "1", "--quiet", "--out", killed]
    p = run(*args[:-1], unbroken)
    check(p.returncode == 0, f"the unbroken one-process run: {p.stderr[-300:]}")
    proc = subprocess.Popen([MPIEXEC, "-np", "2", "--oversubscribe", IGE, *args], env=MPI_ENV,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)
    pointer = os.path.join(killed, "checkpoint", "resume.bin")
    t0 = time.time()
    while not os.path.exists(pointer) and proc.poll() is None and time.time() - t0 < 300:
        time.sleep(0.005)
    time.sleep(0.3)
    was_running = proc.poll() is None
    # mpirun and both ranks (Open MPI may give the ranks process groups of their own, so each
    # process that names the run folder is killed, and waited for).
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    for _ in range(200):
        alive = []
        for pid in filter(str.isdigit, os.listdir("/proc")):
            try:
                with open(f"/proc/{pid}/cmdline", "rb") as f:
                    if killed.encode() in f.read():
                        alive.append(int(pid))
            except OSError:
                pass
        for pid in alive:
            try:
                os.kill(pid, signal.SIGKILL)
            except OSError:
                pass
        if not alive:
            break
        time.sleep(0.05)
    check(was_running, "the split run was still running when killed")
    names = sorted(os.listdir(os.path.join(killed, "checkpoint")))
    check(any(n.startswith("resume.rank0.") for n in names) and
          any(n.startswith("resume.rank1.") for n in names), f"one resume file per rank: {names}")
    p = run("train", "--resume", killed)
    check(p.returncode == 2 and "mpirun -np 2" in p.stderr,
          f"a split run resumed in one process: {p.returncode} {p.stderr[-400:]}")
    p = run("train", "--resume", killed, "--quiet", ranks=2)
    check(p.returncode == 0, f"split resume: {p.stderr[-3000:]}")
    if p.returncode == 0:
        ma = metrics_without_times(os.path.join(unbroken, "metrics.csv"))
        mb = metrics_without_times(os.path.join(killed, "metrics.csv"))
        check(ma == mb, f"killed and resumed on 2 ranks: metrics.csv differs:\n{ma}\n{mb}")
        check(read(os.path.join(unbroken, "checkpoint", "policy.json")) ==
              read(os.path.join(killed, "checkpoint", "policy.json")),
              "killed and resumed on 2 ranks: the weights differ")
        names = os.listdir(os.path.join(killed, "checkpoint"))
        check(not any(n.startswith("resume") for n in names) and "final.bin" in names,
              f"a finished split run keeps final files, no resume files: {names}")

    # The robustness grid: cells dealt out over the ranks, one process's CSV.
    grid = ["robustness", "--runs", "oracle", "random", os.path.join(tmp, "roman-1"), "--arm",
            "kinematic", "--cases", "1-2", "--noise-cm", "0,1", "--episodes", "3", "--envs", "3",
            "--threads", "1", "--quiet"]
    a = run(*grid, "--out", os.path.join(tmp, "grid-1"))
    b = run(*grid, "--out", os.path.join(tmp, "grid-2"), ranks=2)
    check(a.returncode == 0 and b.returncode == 0, f"robustness: {a.stderr[-400:]} {b.stderr[-400:]}")
    if a.returncode == 0 and b.returncode == 0:
        ca = read(os.path.join(tmp, "grid-1", "robustness.csv"))
        check(ca.count(b"\n") == 13 and ca == read(os.path.join(tmp, "grid-2", "robustness.csv")),
              "robustness: the CSVs differ")

    # An experiment: runs dealt out over the ranks, one process's CSVs; a rerun keeps them all.
    exp = ["experiment", "--scene", "deepsea", "--sizes", "6,8", "--methods", "rl,ige,llm-argmax",
           "--seeds", "2", "--env-steps", "20000", "--envs", "32", "--evals", "3", "--threads", "1",
           "--quiet"]
    a = run(*exp, "--out", os.path.join(tmp, "exp-1"))
    b = run(*exp, "--out", os.path.join(tmp, "exp-2"), ranks=2)
    check(a.returncode == 0 and b.returncode == 0, f"experiment: {a.stderr[-400:]} {b.stderr[-400:]}")
    if a.returncode == 0 and b.returncode == 0:
        for f in ("curves.csv", "final.csv", "summary.csv"):
            check(read(os.path.join(tmp, "exp-1", f)) == read(os.path.join(tmp, "exp-2", f)),
                  f"experiment: {f} differs")
        again = run(*exp, "--out", os.path.join(tmp, "exp-2"), ranks=2)
        check(again.returncode == 0 and json.loads(again.stdout.splitlines()[-1])["kept"] == 12,
              f"experiment rerun: {again.stdout[-300:]} {again.stderr[-300:]}")

    # Bad splits: one clear line, exit 2, nothing written.
    bad = os.path.join(tmp, "bad")
    one_eval = [x if x != "9" else "1" for x in deepsea]  # --eval-envs 1
    p = run("train", *one_eval, "--method", "rl", "--out", bad, ranks=2)
    check(p.returncode == 2 and "--eval-envs: 1 envs cannot be split over 2 MPI ranks" in p.stderr
          and not os.path.exists(bad), f"--eval-envs 1 on 2 ranks: {p.returncode} {p.stderr[-500:]}")
    p = run("train", "--resume", os.path.join(tmp, "rnd-1"), ranks=2)
    check(p.returncode == 2 and "has finished" in p.stderr,
          f"--resume of a finished run on 2 ranks: {p.returncode} {p.stderr[-500:]}")

print("test_mpi:", "FAILED" if failures else "ok", len(failures))
sys.exit(1 if failures else 0)
