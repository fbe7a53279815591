"""The openai backend against a loopback chat-completions server of this test's own.

The server speaks the protocol (POST /v1/chat/completions, bearer key checked) and injects, in
turn, 429 (with Retry-After), 500, prose without JSON, an out-of-range rating and a reply slower
than --llm-timeout, before every valid answer. Checks: the run completes, the dictionary holds
only the valid ratings the server sent, the key is in no file and no output; and after kill -9
mid-run, `ige llm dump` holds every state whose reply came back well before the kill.

TLS: against the same server behind HTTPS with a CA this test makes (openssl), the run with
--llm-ca-file of that CA completes; another CA is refused before any request reaches the server,
with an error naming --llm-ca-file; plain http:// to a host that is not loopback is refused before
anything is sent. Two runs at once on one --dictionary file keep every valid reply.

Usage: test_llm_openai.py path/to/ige
"""
import json
import os
import re
import signal
import ssl
import subprocess
import sys
import tempfile
import threading
import time
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

IGE = sys.argv[1]
KEY = "sk-test-" + os.urandom(12).hex()
FAULTS = ["429", "500", "prose", "range", "slow"]


def answer(prompt):
    """The correct ratings for a DeepSea paper-variant state prompt."""
    x, y = map(int, re.search(r"Agent position: x=(\d+), y=(\d+)", prompt).groups())
    gx, gy = map(int, re.search(r"Goal position: x=(\d+), y=(\d+)", prompt).groups())
    cols, rows = gx - x, gy - y
    if cols <= 0:
        return {"down": 1.0, "down-right": 1.0}
    if cols == rows:
        return {"down": 0.0, "down-right": 1.0}
    if cols < rows:
        return {"down": 0.25, "down-right": 0.75}
    return {"down": 0.0, "down-right": 0.0}


class Server:
    def __init__(self, faults=True, delay=0.0, tls=None, fault_kinds=None, answer_fn=None):
        # fault_kinds: the faults each state gets in turn before its valid answer (FAULTS by
        # default; scripts/soak.py adds "reset", a connection closed without a reply).
        self.faults, self.delay = faults, delay
        self.answer = answer_fn or answer  # the valid ratings of a state prompt
        self.fault_kinds = list(fault_kinds or FAULTS)
        self.requests = 0  # POSTs that reached the handler (after any TLS handshake)
        self.lock = threading.Lock()
        self.tries = {}
        self.seen = {f: 0 for f in self.fault_kinds}
        self.valid = {}  # state text -> (ratings, time sent)
        self.bad_auth = 0
        self.temperatures = set()  # the "temperature" of every request
        outer = self

        class Handler(BaseHTTPRequestHandler):
            def log_message(self, *a):
                pass

            def reply(self, code, body, headers=()):
                data = body.encode()
                try:
                    self.send_response(code)
                    for k, v in headers:
                        self.send_header(k, v)
                    self.send_header("Content-Type", "application/json")
                    self.send_header("Content-Length", str(len(data)))
                    self.end_headers()
                    self.wfile.write(data)
                except (BrokenPipeError, ConnectionResetError):
                    pass

            def do_POST(self):
                with outer.lock:
                    outer.requests += 1
                body = json.loads(self.rfile.read(int(self.headers["Content-Length"])))
                if self.path != "/v1/chat/completions":
                    return self.reply(404, "{}")
                if self.headers.get("Authorization") != "Bearer " + KEY:
                    outer.bad_auth += 1
                    return self.reply(401, '{"error": "bad key"}')
                user = body["messages"][1]["content"]
                with outer.lock:
                    outer.temperatures.add(body.get("temperature"))
                state = user.split("State:\n", 1)[1].split("\nActions:", 1)[0]
                # Every state gets each fault once (429, 500, prose, out of range, too slow),
                # then its valid answer: with --llm-retries >= 5 every state must end rated.
                with outer.lock:
                    k = outer.tries.get(state, 0)
                    outer.tries[state] = k + 1
                kinds = outer.fault_kinds
                kind = kinds[k] if outer.faults and k < len(kinds) else "ok"
                if kind == "reset":
                    outer.seen[kind] += 1
                    self.close_connection = True
                    try:
                        self.connection.shutdown(2)
                    except OSError:
                        pass
                    return None
                if kind == "429":
                    outer.seen[kind] += 1
                    return self.reply(429, '{"error": "slow down"}', [("Retry-After", "0")])
                if kind == "500":
                    outer.seen[kind] += 1
                    return self.reply(500, '{"error": "boom"}')
                if kind == "slow":
                    outer.seen[kind] += 1
                    time.sleep(3.0)  # beyond --llm-timeout 1.5
                    content = json.dumps({"ratings": answer(user)})
                elif kind == "prose":
                    outer.seen[kind] += 1
                    content = "Moving down-right looks best here, I would say."
                elif kind == "range":
                    outer.seen[kind] += 1
                    content = json.dumps({"ratings": {"down": 1.7, "down-right": -0.2}})
                else:
                    if outer.delay:
                        time.sleep(outer.delay)
                    r = outer.answer(user)
                    content = "Reasoning first.\n```json\n" + json.dumps({"ratings": r}) + "\n```"
                chat = {"id": "x", "object": "chat.completion",
                        "choices": [{"index": 0, "message": {"role": "assistant", "content": content},
                                     "finish_reason": "stop"}]}
                self.reply(200, json.dumps(chat))
                if kind == "ok":
                    with outer.lock:
                        outer.valid[state] = (r, time.time())

        self.httpd = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self.httpd.daemon_threads = True
        scheme = "http"
        if tls is not None:  # (cert, key) files
            ctx = ssl.SSLContext(ssl.PROTOCOL_TLS_SERVER)
            ctx.load_cert_chain(*tls)
            self.httpd.socket = ctx.wrap_socket(self.httpd.socket, server_side=True,
                                                do_handshake_on_connect=False)
            # A client that refuses our certificate is what the test wants: no traceback.
            self.httpd.handle_error = lambda request, address: None
            scheme = "https"
        self.url = "%s://127.0.0.1:%d/v1" % (scheme, self.httpd.server_address[1])
        threading.Thread(target=self.httpd.serve_forever, daemon=True).start()


def dump(dictionary):
    out = subprocess.run([IGE, "llm", "dump", "--dictionary", dictionary, "--json"],
                         capture_output=True, text=True, check=True).stdout
    return [json.loads(line) for line in out.splitlines()]


def files_contain(root, needle):
    for dirpath, _, names in os.walk(root):
        for n in names:
            with open(os.path.join(dirpath, n), "rb") as f:
                if needle.encode() in f.read():
                    return os.path.join(dirpath, n)
    return None


def test_faulty_server(tmp):
    srv = Server(faults=True)
    out = os.path.join(tmp, "run")
    env = dict(os.environ, OPENAI_API_KEY=KEY)
    p = subprocess.run(
        [IGE, "train", "--scene", "deepsea", "--size", "6", "--method", "ige", "--llm", "openai",
         "--llm-url", srv.url, "--llm-model", "test-model", "--llm-timeout", "1.5",
         "--llm-temperature", "0.3", "--llm-retries", "8", "--llm-backoff", "0.01",
         "--llm-max-in-flight", "4",
         "--env-steps", "20000", "--envs", "64", "--evals", "2", "--out", out],
        capture_output=True, text=True, env=env, timeout=300)
    assert p.returncode == 0, p.stderr
    summary = json.load(open(os.path.join(out, "summary.json")))
    assert summary["completed"] is True
    assert all(srv.seen[f] > 0 for f in FAULTS), srv.seen
    assert srv.bad_auth == 0
    assert srv.temperatures == {0.3}, srv.temperatures
    rows = dump(os.path.join(out, "dictionary.sqlite"))
    assert rows, "no ratings stored"
    states = {}
    for r in rows:
        assert 0.0 <= r["rating"] <= 1.0
        assert r["backend"] == "openai" and r["model"] == "test-model/t0.3"
        states.setdefault(r["state"], {})[r["action"]] = r["rating"]
    for s, ratings in states.items():
        assert s in srv.valid, "stored a state the server never answered validly: " + s
        assert ratings == srv.valid[s][0], (s, ratings, srv.valid[s][0])
    assert summary["llm_queries"] == len(states), (summary, len(states))
    assert files_contain(tmp, KEY) is None, "the key was written to " + str(files_contain(tmp, KEY))
    assert KEY not in p.stdout and KEY not in p.stderr
    srv.httpd.shutdown()


def test_kill_minus_9(tmp):
    srv = Server(faults=False, delay=0.03)
    out = os.path.join(tmp, "kill")
    env = dict(os.environ, OPENAI_API_KEY=KEY)
    p = subprocess.Popen(
        [IGE, "train", "--scene", "deepsea", "--size", "200", "--method", "ige", "--llm", "openai",
         "--llm-url", srv.url, "--llm-model", "m", "--llm-max-in-flight", "2",
         "--env-steps", "100000000", "--envs", "256", "--quiet", "--out", out],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env)
    deadline = time.time() + 60
    while len(srv.valid) < 40 and time.time() < deadline:
        time.sleep(0.05)
    assert len(srv.valid) >= 40, "the run sent too few requests"
    time.sleep(1.0)
    kill_time = time.time()
    p.send_signal(signal.SIGKILL)
    p.wait()
    with srv.lock:
        before = {s for s, (_, t) in srv.valid.items() if t < kill_time - 0.5}
    st = json.loads(subprocess.run([IGE, "llm", "stats", "--dictionary",
                                    os.path.join(out, "dictionary.sqlite"), "--json"],
                                   capture_output=True, text=True, check=True).stdout)
    stored = {r["state"] for r in dump(os.path.join(out, "dictionary.sqlite"))}
    missing = before - stored
    assert not missing, "lost %d committed states, e.g. %s" % (len(missing), next(iter(missing)))
    assert st["states"] == len(stored) and st["entries"] == 2 * len(stored)
    assert not os.path.exists(os.path.join(out, "summary.json"))
    srv.httpd.shutdown()


def test_endpoint_errors(tmp):
    env = dict(os.environ)
    env.pop("OPENAI_API_KEY", None)
    base = [IGE, "train", "--scene", "deepsea", "--size", "5", "--method", "ige", "--llm", "openai",
            "--env-steps", "5000", "--envs", "16"]
    p = subprocess.run(base + ["--llm-url", "http://127.0.0.1:9/v1", "--out", os.path.join(tmp, "nokey")],
                       capture_output=True, text=True, env=env)
    assert p.returncode == 2 and "OPENAI_API_KEY" in p.stderr, p.stderr
    assert not os.path.exists(os.path.join(tmp, "nokey", "summary.json"))
    env["OPENAI_API_KEY"] = KEY
    p = subprocess.run(base + ["--out", os.path.join(tmp, "nourl")], capture_output=True, text=True, env=env)
    assert p.returncode == 2 and "--llm-url" in p.stderr, p.stderr
    # Nothing listens on port 9 (discard) on loopback here: refused, retried, then a clear error.
    p = subprocess.run(base + ["--llm-url", "http://127.0.0.1:9/v1", "--llm-retries", "1",
                               "--llm-backoff", "0.01", "--out", os.path.join(tmp, "down")],
                       capture_output=True, text=True, env=env, timeout=120)
    assert p.returncode == 1, (p.returncode, p.stderr)
    assert "127.0.0.1:9" in p.stderr and KEY not in p.stderr
    s = json.load(open(os.path.join(tmp, "down", "summary.json")))
    assert s["completed"] is False


def test_shared_dictionary(tmp):
    """Two runs at once on one --dictionary file: every valid reply the server sent is stored."""
    srv = Server(faults=False, delay=0.01)
    shared = os.path.join(tmp, "shared.sqlite")
    env = dict(os.environ, OPENAI_API_KEY=KEY)
    procs = [subprocess.Popen(
        [IGE, "train", "--scene", "deepsea", "--size", "14", "--method", "ige", "--llm", "openai",
         "--llm-url", srv.url, "--llm-model", "m", "--llm-max-in-flight", "4", "--dictionary",
         shared, "--env-steps", "30000", "--envs", "64", "--evals", "1", "--seed", str(seed),
         "--quiet", "--out", os.path.join(tmp, "shared%d" % seed)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env) for seed in (1, 2)]
    for p in procs:
        _, err = p.communicate(timeout=300)
        assert p.returncode == 0, err
    stored = {}
    for r in dump(shared):
        stored.setdefault(r["state"], {})[r["action"]] = r["rating"]
    assert srv.valid, "no request reached the server"
    missing = [s for s in srv.valid if s not in stored]
    assert not missing, "%d replies lost, e.g. %s" % (len(missing), missing[0])
    for s, (ratings, _) in srv.valid.items():
        assert stored[s] == ratings, (s, stored[s], ratings)
    # Each run loads the file when it starts and asks for what it has not loaded, so a state met
    # by both while neither had it is asked twice (at most twice: once per run).
    assert all(n <= 2 for n in srv.tries.values()), max(srv.tries.values())
    srv.httpd.shutdown()


def make_ca(tmp, name):
    """A self-signed CA and a server certificate for 127.0.0.1 signed by it: (ca.pem, cert, key)."""
    d = os.path.join(tmp, name)
    os.makedirs(d)
    f = lambda n: os.path.join(d, n)  # noqa: E731
    run = lambda *a: subprocess.run(["openssl", *a], check=True, capture_output=True)  # noqa: E731
    run("req", "-x509", "-newkey", "rsa:2048", "-nodes", "-keyout", f("ca.key"), "-out",
        f("ca.pem"), "-days", "2", "-subj", "/CN=ige test CA " + name)
    run("req", "-newkey", "rsa:2048", "-nodes", "-keyout", f("srv.key"), "-out", f("srv.csr"),
        "-subj", "/CN=127.0.0.1")
    with open(f("ext"), "w") as e:
        e.write("subjectAltName=IP:127.0.0.1\n")
    run("x509", "-req", "-in", f("srv.csr"), "-CA", f("ca.pem"), "-CAkey", f("ca.key"),
        "-CAcreateserial", "-out", f("srv.pem"), "-days", "2", "-extfile", f("ext"))
    return f("ca.pem"), f("srv.pem"), f("srv.key")


def test_tls(tmp):
    ca, cert, key = make_ca(tmp, "right")
    wrong_ca, _, _ = make_ca(tmp, "wrong")
    srv = Server(faults=False, tls=(cert, key))
    assert srv.url.startswith("https://")
    env = dict(os.environ, OPENAI_API_KEY=KEY)
    base = [IGE, "train", "--scene", "deepsea", "--size", "5", "--method", "ige", "--llm", "openai",
            "--llm-url", srv.url, "--llm-model", "m", "--env-steps", "4000", "--envs", "16",
            "--evals", "1", "--quiet"]
    # The right CA: rated over TLS, the key checked by the server.
    out = os.path.join(tmp, "tls-ok")
    p = subprocess.run(base + ["--llm-ca-file", ca, "--out", out], capture_output=True,
                       text=True, env=env, timeout=300)
    assert p.returncode == 0, p.stderr
    assert srv.requests > 0 and srv.bad_auth == 0 and srv.valid, (srv.requests, srv.bad_auth)
    assert dump(os.path.join(out, "dictionary.sqlite")), "no ratings stored over TLS"
    # Another CA, and the system's (which never signed this server): refused at the handshake,
    # so no request (and no key) reached the server; the message says what to give.
    for extra, name in ((["--llm-ca-file", wrong_ca], "tls-wrong"), ([], "tls-system")):
        before = srv.requests
        p = subprocess.run(base + extra + ["--out", os.path.join(tmp, name)], capture_output=True,
                           text=True, env=env, timeout=300)
        assert p.returncode != 0, (name, p.stderr)
        assert "TLS" in p.stderr and "--llm-ca-file" in p.stderr, (name, p.stderr)
        assert KEY not in p.stderr
        assert srv.requests == before, (name, "a request got through", srv.requests, before)
    srv.httpd.shutdown()
    # Plain http to a host that is not loopback (TEST-NET-1, never routed): refused up front.
    t0 = time.time()
    p = subprocess.run([IGE, "train", "--scene", "deepsea", "--size", "5", "--method", "ige",
                        "--llm", "openai", "--llm-url", "http://192.0.2.1/v1", "--env-steps",
                        "4000", "--out", os.path.join(tmp, "clear")],
                       capture_output=True, text=True, env=env, timeout=60)
    assert p.returncode == 2 and "clear text" in p.stderr and "https://" in p.stderr, p.stderr
    assert time.time() - t0 < 20, "refused without trying to connect"
    # --llm-ca-file that cannot be read: named.
    p = subprocess.run(base + ["--llm-ca-file", os.path.join(tmp, "nope.pem"), "--out",
                               os.path.join(tmp, "noca")], capture_output=True, text=True, env=env)
    assert p.returncode == 2 and "--llm-ca-file" in p.stderr and "nope.pem" in p.stderr, p.stderr


def misreads_row_2(prompt):
    """The correct ratings, except in row y=2, where "down" is rated 1 and "down-right" 0."""
    if re.search(r"Agent position: x=\d+, y=2\.", prompt):
        return {"down": 1.0, "down-right": 0.0}
    return answer(prompt)


def test_agreement(tmp):
    """`ige llm agreement` with the openai backend: every reachable state of DeepSea 6 rated once
    (the paper variant's rows 0-4: 15 states), the agreement with the rules by row, and a
    dictionary that replay and training reuse without asking again."""
    srv = Server(faults=False, answer_fn=misreads_row_2)
    env = dict(os.environ, OPENAI_API_KEY=KEY)
    d = os.path.join(tmp, "agreement.sqlite")
    base = [IGE, "llm", "agreement", "--scene", "deepsea", "--size", "6", "--dictionary", d,
            "--json", "--quiet"]
    p = subprocess.run(base + ["--llm", "openai", "--llm-url", srv.url, "--llm-model", "m"],
                       capture_output=True, text=True, env=env, timeout=120)
    assert p.returncode == 0, p.stderr
    j = json.loads(p.stdout)
    assert j["rater"] == "openai/m" and j["states"] == 15 and j["states_unrated"] == 0, j
    assert len(srv.valid) == 15 and j["llm_queries"] == 15, (len(srv.valid), j)
    # Row 2 (x = 0, 1, 2): on the path (2, 2) the argmax plays "down" (disagrees, error 1 per
    # action); off it the rules rate both moves 0, so "down" agrees, at an error of 0.5.
    assert abs(j["argmax_agreement"] - 14 / 15) < 1e-9, j
    assert abs(j["mean_abs_error"] - 2 / 15) < 1e-6, j
    assert j["states_differing"] == 3 and j["by"] == "row", j
    rows = {g["row"]: g for g in j["groups"]}
    assert sorted(rows) == [0, 1, 2, 3, 4] and [rows[r]["states"] for r in rows] == [1, 2, 3, 4, 5]
    assert abs(rows[2]["argmax_agreement"] - 2 / 3) < 1e-9 and abs(rows[2]["mean_abs_error"] - 2 / 3) < 1e-6
    assert all(rows[r]["argmax_agreement"] == 1 and rows[r]["mean_abs_error"] == 0 for r in (0, 1, 3, 4))
    # The same numbers from the dictionary alone, with no request.
    before = srv.requests
    p = subprocess.run(base + ["--llm", "replay"], capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    r = json.loads(p.stdout)
    assert srv.requests == before
    for k in ("states", "argmax_agreement", "mean_abs_error", "states_differing", "groups"):
        assert r[k] == j[k], (k, r[k], j[k])
    # Training on the cached ratings offline: no query, no miss.
    out = os.path.join(tmp, "offline")
    p = subprocess.run([IGE, "train", "--scene", "deepsea", "--size", "6", "--method", "ige",
                        "--llm", "replay", "--dictionary", d, "--env-steps", "5000", "--envs", "64",
                        "--evals", "1", "--quiet", "--out", out], capture_output=True, text=True,
                       timeout=120)
    assert p.returncode == 0, p.stderr
    s = json.load(open(os.path.join(out, "summary.json")))
    assert s["llm_misses"] == 0 and s["dictionary_states"] == 15, s
    assert srv.requests == before
    srv.httpd.shutdown()


if __name__ == "__main__":
    with tempfile.TemporaryDirectory() as tmp:
        test_endpoint_errors(tmp)
        test_faulty_server(tmp)
        test_kill_minus_9(tmp)
        test_tls(tmp)
        test_shared_dictionary(tmp)
        test_agreement(tmp)
    print("ok")
