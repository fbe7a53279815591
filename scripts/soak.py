#!/usr/bin/env python3
"""Soak: `ige train --llm openai` for MINUTES against the loopback faulty rater of
tests/apps/test_llm_openai.py (each state gets 429, 500, prose, an out-of-range rating, a reply
slower than the timeout and a connection reset, in turn, before its valid answer). Samples the
process's resident memory and open file descriptors every 10 s into OUT/soak.csv, stops the run
(SIGKILL) at the end, and checks that every rating in the dictionary is the valid one the server
sent for that state and that every valid reply sent more than 60 s before the stop is stored.

Usage: /usr/bin/python3 scripts/soak.py build/ige [MINUTES (30)] [OUT (runs/soak)]
"""
import csv
import importlib.util
import os
import shutil
import signal
import subprocess
import sys
import time

IGE = sys.argv[1]
MINUTES = float(sys.argv[2]) if len(sys.argv) > 2 else 30.0
OUT = sys.argv[3] if len(sys.argv) > 3 else "runs/soak"

here = os.path.dirname(os.path.abspath(__file__))
spec = importlib.util.spec_from_file_location(
    "faulty", os.path.join(here, "..", "tests", "apps", "test_llm_openai.py"))
faulty = importlib.util.module_from_spec(spec)
argv, sys.argv = sys.argv, [sys.argv[0], IGE]  # the test module reads the binary from argv
spec.loader.exec_module(faulty)
sys.argv = argv


def sample(pid):
    with open("/proc/%d/status" % pid) as f:
        rss = next(int(l.split()[1]) for l in f if l.startswith("VmRSS:"))
    return rss, len(os.listdir("/proc/%d/fd" % pid))


def main():
    shutil.rmtree(OUT, ignore_errors=True)
    os.makedirs(OUT)
    srv = faulty.Server(fault_kinds=faulty.FAULTS + ["reset"])
    env = dict(os.environ, OPENAI_API_KEY=faulty.KEY)
    run = os.path.join(OUT, "run")
    cmd = [IGE, "train", "--scene", "deepsea", "--variant", "paper", "--size", "128",
           "--method", "ige", "--llm", "openai", "--llm-url", srv.url, "--llm-model", "m",
           "--llm-timeout", "1.5", "--llm-retries", "7", "--llm-backoff", "0.05",
           "--llm-max-in-flight", "8", "--envs", "64", "--env-steps", "2000000000",
           "--evals", "200", "--quiet", "--out", run]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                            env=env)
    t0 = time.time()
    rows = []
    with open(os.path.join(OUT, "soak.csv"), "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["t_s", "rss_kb", "fds", "requests", "valid_replies"])
        while time.time() - t0 < MINUTES * 60 and proc.poll() is None:
            rss, fds = sample(proc.pid)
            row = [round(time.time() - t0), rss, fds, srv.requests, len(srv.valid)]
            rows.append(row)
            w.writerow(row)
            f.flush()
            print("t=%5ds rss=%7d kB fds=%3d requests=%6d rated=%5d" % tuple(row), flush=True)
            time.sleep(10)
    alive = proc.poll() is None
    stop = time.time()
    proc.send_signal(signal.SIGKILL)
    _, err = proc.communicate()
    failures = []
    if not alive:
        failures.append("the run ended by itself before the soak did: " + err[-500:])
    stored = {}
    for r in faulty.dump(os.path.join(run, "dictionary.sqlite")):
        stored.setdefault(r["state"], {})[r["action"]] = r["rating"]
    for state, ratings in stored.items():
        if state not in srv.valid or srv.valid[state][0] != ratings:
            failures.append("stored rating not the server's valid one: %r %r" % (state, ratings))
    lost = [s for s, (_, t) in srv.valid.items() if t < stop - 60 and s not in stored]
    if lost:
        failures.append("%d valid replies lost, e.g. %r" % (len(lost), lost[0]))
    if srv.bad_auth:
        failures.append("%d requests without the key" % srv.bad_auth)
    # Flat: the last quarter's peak within 10 % (RSS) and 4 (fds) of the second quarter's.
    q = max(1, len(rows) // 4)
    mid, last = rows[q:2 * q] or rows, rows[-q:]
    rss_mid, rss_last = max(r[1] for r in mid), max(r[1] for r in last)
    fd_mid, fd_last = max(r[2] for r in mid), max(r[2] for r in last)
    summary = ("soak: %.1f min, %d requests, %d states rated, %d stored, faults %s; RSS %d -> %d kB "
               "(2nd quarter peak %d, last %d), fds %d -> %d (peaks %d, %d)" % (
                   (stop - t0) / 60, srv.requests, len(srv.valid), len(stored), srv.seen,
                   rows[0][1], rows[-1][1], rss_mid, rss_last, rows[0][2], rows[-1][2], fd_mid,
                   fd_last))
    print(summary)
    if rss_last > 1.1 * rss_mid:
        failures.append("RSS grew: %d -> %d kB" % (rss_mid, rss_last))
    if fd_last > fd_mid + 4:
        failures.append("file descriptors grew: %d -> %d" % (fd_mid, fd_last))
    with open(os.path.join(OUT, "summary.txt"), "w") as f:
        f.write(summary + "\n" + "\n".join(failures) + "\n")
    srv.httpd.shutdown()
    for m in failures:
        print("FAIL:", m)
    sys.exit(1 if failures else 0)


if __name__ == "__main__":
    main()
