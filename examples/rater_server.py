r"""A minimal OpenAI-compatible chat-completions server rating actions for `ige train --llm openai`.

It shows where a local model plugs into IGE-LLM: ige posts one chat request per new state to
BASE/chat/completions, and reads the ratings out of the reply; this server answers them with
`stand_in_model` below, a trivial stand-in (THE PLACE TO CALL A REAL MODEL), using only the
standard library (http.server).

Train against it (two terminals; ige needs OPENAI_API_KEY set, this server ignores its value):

    /usr/bin/python3 examples/rater_server.py --port 8000
    OPENAI_API_KEY=local build/ige train --scene deepsea --size 8 --method ige --llm openai \
        --llm-url http://127.0.0.1:8000/v1 --llm-model local --env-steps 200000 --out runs/ds8-local

(`--llm-url` is the base URL, ige appends /chat/completions; `--llm-model` is sent as "model" and
recorded with every rating; `--llm-temperature`, `--llm-timeout`, `--llm-retries` and
`--llm-max-in-flight` are the other knobs, `build/ige train --help` lists them.) Each state is
asked once: its ratings go to the run's dictionary (DIR/dictionary.sqlite; `build/ige llm dump
--dictionary DIR/dictionary.sqlite` lists them), which a later run reuses with `--dictionary FILE`
or `--llm replay`. Plain http:// is allowed to loopback only; ige refuses it to any other host.

What ige sends (systems/llm/prompt.cpp, openai_rater.cpp), as a JSON body:

    {"model": "local", "temperature": 0.7,
     "messages": [{"role": "system", "content": "You are an expert assistant ... Task: <the
                    scene's goal> ... reply only with a JSON object of the form
                    {\"ratings\": {\"<action>\": <number>, ...}}."},
                  {"role": "user", "content": "State:\n<phi(s)>\nActions:\n- down\n- down-right
                    \nRate each action in [0, 1] as {\"ratings\": {\"down\": <number>,
                    ...}}."}]}

What it reads back (systems/llm/reply.cpp): choices[0].message.content, in which the last
balanced {...} that holds "ratings" wins (prose or a chain of thought before it is fine), with a
number in [0, 1] for every listed action. Anything else (no JSON, a missing action, a rating out
of range, HTTP 5xx or 429) is retried up to --llm-retries times; other 4xx stop the run.

Usage: rater_server.py [--host 127.0.0.1] [--port 8000] [--quiet]
--port 0 picks a free port; the first line printed is "listening on http://HOST:PORT/v1".
"""
import argparse
import json
import re
import signal
import sys
import threading
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer


def parse_prompt(messages):
    """The pieces of ige's rating prompt: (system text, state text phi(s), action names)."""
    system = next((m["content"] for m in messages if m.get("role") == "system"), "")
    user = next(m["content"] for m in messages if m.get("role") == "user")
    # The user message is "State:\n<phi(s)>\nActions:\n- a\n- b\nRate each action ...".
    state = user.split("State:\n", 1)[1].split("\nActions:", 1)[0]
    actions = re.findall(r"^- (.+)$", user.split("\nActions:", 1)[1], flags=re.M)
    return system, state, actions


def stand_in_model(system, state, actions):
    """Returns the reply text, the assistant message's content.

    ===== THE PLACE TO CALL A REAL MODEL =====
    Replace this body with your model: send `system` and the user prompt (or build your own from
    `state` and `actions`) to llama.cpp, vLLM, transformers' pipeline(...), etc., and return its
    text; ige parses {"ratings": {...}} out of it. For example, with transformers:

        out = pipe([{"role": "system", "content": system},
                    {"role": "user", "content": user}], max_new_tokens=64)
        return out[0]["generated_text"][-1]["content"]

    The stand-in below knows one rule of DeepSea (down-right while the goal's column can still be
    reached) and rates every action 0.5 in every other state and scene (ROMAN's included).
    """
    m = re.search(r"Agent position: x=(\d+), y=(\d+)\. Goal position: x=(\d+), y=(\d+)", state)
    ratings = {a: 0.5 for a in actions}
    if m and set(actions) == {"down", "down-right"}:
        x, y, gx, gy = map(int, m.groups())
        if 0 < gx - x <= gy - y:  # the goal is still reachable and needs right moves
            ratings = {"down": 0.0, "down-right": 1.0}
    return json.dumps({"ratings": ratings})


class Handler(BaseHTTPRequestHandler):
    protocol_version = "HTTP/1.1"  # keep-alive: ige reuses its connections
    requests = 0  # POSTs answered, over all threads
    lock = threading.Lock()
    quiet = False

    def log_message(self, fmt, *args):  # one line per request unless --quiet
        if not self.quiet:
            sys.stderr.write("rater_server: " + fmt % args + "\n")

    def send_json(self, code, obj):
        data = json.dumps(obj).encode()
        self.send_response(code)
        self.send_header("Content-Type", "application/json")
        self.send_header("Content-Length", str(len(data)))
        self.end_headers()
        self.wfile.write(data)

    def do_GET(self):
        # GET /v1/models, which some clients ask first (ige does not).
        if self.path.rstrip("/").endswith("/models"):
            return self.send_json(200, {"object": "list", "data": [
                {"id": "local", "object": "model", "owned_by": "rater_server"}]})
        self.send_json(404, {"error": {"message": "not found: " + self.path}})

    def do_POST(self):
        body = self.rfile.read(int(self.headers.get("Content-Length", 0)))
        if not self.path.rstrip("/").endswith("/chat/completions"):
            return self.send_json(404, {"error": {"message": "not found: " + self.path}})
        try:
            req = json.loads(body)
            system, state, actions = parse_prompt(req["messages"])
        except (ValueError, KeyError, IndexError, StopIteration) as e:
            # A 400 stops ige's run (4xx other than 429 is not retried): the prompt is not ige's.
            return self.send_json(400, {"error": {"message": "not an ige rating prompt: %r" % e}})
        content = stand_in_model(system, state, actions)
        with Handler.lock:
            Handler.requests += 1
        # The chat-completions response; ige reads choices[0].message.content only.
        self.send_json(200, {
            "id": "chatcmpl-%d" % Handler.requests, "object": "chat.completion",
            "model": req.get("model", "local"),
            "choices": [{"index": 0, "finish_reason": "stop",
                         "message": {"role": "assistant", "content": content}}],
        })


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--host", default="127.0.0.1",
                   help="address to listen on (ige sends plain http only to loopback)")
    p.add_argument("--port", type=int, default=8000, help="port; 0 picks a free one")
    p.add_argument("--quiet", action="store_true", help="no line per request")
    args = p.parse_args()
    Handler.quiet = args.quiet
    # Threads: ige keeps up to --llm-max-in-flight (8) requests open at once.
    httpd = ThreadingHTTPServer((args.host, args.port), Handler)
    httpd.daemon_threads = True
    host, port = httpd.server_address[:2]
    print("listening on http://%s:%d/v1" % (host, port), flush=True)
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(0))  # kill PID: the count below, then exit
    try:
        httpd.serve_forever()
    except KeyboardInterrupt:
        pass
    finally:
        httpd.server_close()
        print("answered %d rating requests" % Handler.requests, flush=True)


if __name__ == "__main__":
    main()
