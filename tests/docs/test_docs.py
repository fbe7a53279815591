#!/usr/bin/python3
"""The documentation against the build and the tree:
 1. docs/cli.md is scripts/gen_cli_docs.py's output for this build (the --help is current);
 2. every relative link in README.md, docs/**/*.md, bench/README.md and examples/**/*.md
    resolves to a file or folder of the repository (an anchor after # is not checked);
 3. no markdown file of the repository (outside build*/ and .git) names the shared folder beside
    the checkout or an absolute path under the machine's work folder;
 4. every fenced code block whose info string is `sh test` in README.md and docs/**/*.md runs
    with `bash -e` and exits 0 within its time limit.
Runnable blocks run in a scratch folder that mirrors the repository root: each top-level entry of
the repository is a symlink there (build/ to the folder of the ige under test), except the output
folders runs/, out/ and frames/, which start empty. So the commands run as written (build/ige,
scripts/...), and what they write under runs/ stays out of the tree and is deleted afterwards; the
blocks of one file share one scratch folder and run in the file's order. A block that uses
build/python is skipped when the build has no Python module (the sanitizer builds).
Usage: test_docs.py path/to/ige
"""
import difflib
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
import urllib.parse

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
SCALE = max(1, int(os.environ.get("IGE_TEST_TIMEOUT_SCALE", "1") or 1))
BLOCK_LIMIT_S = 120 * SCALE  # one runnable block
OUTPUT_DIRS = ("runs", "out", "frames")
FENCE = re.compile(r"^(\s*)(`{3,}|~{3,})(.*)$")

failures = []


def fail(msg):
    failures.append(msg)
    print("FAIL " + msg, flush=True)


def rel(path):
    return os.path.relpath(path, REPO)


def read(path):
    with open(path, encoding="utf-8") as f:
        return f.read()


def md_files(patterns):
    """README.md, docs/**/*.md ... as paths, sorted; patterns are (folder, recursive) or a file."""
    out = []
    for p in patterns:
        if isinstance(p, str):
            if os.path.isfile(os.path.join(REPO, p)):
                out.append(os.path.join(REPO, p))
            continue
        folder, recursive = p
        top = os.path.join(REPO, folder)
        for root, dirs, files in os.walk(top):
            dirs.sort()
            out += [os.path.join(root, f) for f in sorted(files) if f.endswith(".md")]
            if not recursive:
                break
    return out


def blocks(text):
    """Fenced code blocks: (index of the opening fence's line, of the closing one's, info
    string, body)."""
    lines = text.split("\n")
    found, i = [], 0
    while i < len(lines):
        m = FENCE.match(lines[i])
        if not m or (m.group(2)[0] == "`" and "`" in m.group(3)):
            i += 1
            continue
        indent, fence, info = len(m.group(1)), m.group(2), m.group(3).strip()
        body, j = [], i + 1
        while j < len(lines):
            c = FENCE.match(lines[j])
            if c and c.group(2)[0] == fence[0] and len(c.group(2)) >= len(fence) \
                    and not c.group(3).strip():
                break
            line = lines[j]
            body.append(line[indent:] if line[:indent].strip() == "" else line.lstrip())
            j += 1
        found.append((i, j, " ".join(info.split()), "\n".join(body) + "\n"))
        i = j + 1
    return found


def prose(text):
    """The text without its fenced code blocks and inline code spans (links there are examples),
    line numbers kept."""
    lines = text.split("\n")
    for first, last, _, _ in blocks(text):
        for k in range(first, min(last + 1, len(lines))):
            lines[k] = ""
    out = "\n".join(lines)
    # A code span ends at its paragraph's end; blanked with its newlines kept.
    return re.sub(r"(`+)(?:(?!\1)[^\n]|\n(?![ \t]*\n))+?\1",
                  lambda m: re.sub(r"[^\n]", " ", m.group(0)), out)


LINK_PATTERNS = [
    re.compile(r"!?\[[^\]\n]*\]\(\s*<?([^)\s>]+)>?(?:\s+(?:\"[^\"]*\"|'[^']*'))?\s*\)"),
    re.compile(r"^\s{0,3}\[[^\]\n]+\]:\s*<?(\S+?)>?(?:\s|$)", re.M),
    re.compile(r"<(?:a|img)\b[^>]*?\b(?:href|src)\s*=\s*[\"']([^\"']+)[\"']", re.I),
]


def check_cli(ige):
    gen = os.path.join(REPO, "scripts", "gen_cli_docs.py")
    r = subprocess.run([sys.executable, gen, ige], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                       text=True, timeout=300 * SCALE)
    regen = f"/usr/bin/python3 scripts/gen_cli_docs.py {os.path.relpath(ige, REPO)} > docs/cli.md"
    if r.returncode != 0:
        fail(f"cli: gen_cli_docs.py exited {r.returncode}: {r.stderr.strip()}")
        return
    path = os.path.join(REPO, "docs", "cli.md")
    have = read(path) if os.path.isfile(path) else ""
    if have != r.stdout:
        diff = list(difflib.unified_diff(have.splitlines(), r.stdout.splitlines(),
                                         "docs/cli.md", "gen_cli_docs.py output", lineterm="", n=1))
        fail("cli: docs/cli.md is not this build's --help; regenerate it with\n    " + regen +
             "\n" + "\n".join("    " + d for d in diff[:40]) +
             ("\n    ..." if len(diff) > 40 else ""))
    else:
        print("ok   cli: docs/cli.md is current", flush=True)


def check_links():
    files = md_files(["README.md", ("docs", True), "bench/README.md", ("examples", True)])
    bad = 0
    links = 0
    for path in files:
        text = prose(read(path))
        for pattern in LINK_PATTERNS:
            for m in pattern.finditer(text):
                target = m.group(1)
                if re.match(r"^[A-Za-z][A-Za-z0-9+.-]*:", target) or target.startswith("#"):
                    continue  # a URL (http:, mailto:) or an anchor of this page
                links += 1
                line = text.count("\n", 0, m.start()) + 1
                part = urllib.parse.unquote(target.split("#", 1)[0].split("?", 1)[0])
                base = REPO if part.startswith("/") else os.path.dirname(path)
                dest = os.path.normpath(os.path.join(base, part.lstrip("/")))
                if os.path.relpath(dest, REPO).startswith(".."):
                    fail(f"links: {rel(path)}:{line}: '{target}' points outside the repository")
                    bad += 1
                elif not os.path.exists(dest):
                    fail(f"links: {rel(path)}:{line}: '{target}' does not exist ({rel(dest)})")
                    bad += 1
    if not bad:
        print(f"ok   links: {links} relative links in {len(files)} files resolve", flush=True)


def repository_markdown():
    """Every .md file of the repository: tracked or untracked but not ignored (git), or, without
    git, every one found below the root; never under build*/ or .git."""
    try:
        r = subprocess.run(["git", "-C", REPO, "ls-files", "-z", "--cached", "--others",
                            "--exclude-standard"], stdout=subprocess.PIPE,
                           stderr=subprocess.DEVNULL, timeout=60)
        names = [n for n in r.stdout.decode().split("\0") if n] if r.returncode == 0 else None
    except (OSError, subprocess.SubprocessError):
        names = None
    if names is None:
        names = []
        for root, dirs, files in os.walk(REPO):
            dirs[:] = [d for d in dirs if d != ".git" and
                       not (root == REPO and (d.startswith("build") or d in OUTPUT_DIRS))]
            names += [os.path.relpath(os.path.join(root, f), REPO) for f in files]
    return sorted(n for n in names if n.endswith(".md") and not n.startswith(("build", ".git/"))
                  and os.path.isfile(os.path.join(REPO, n)))


def check_paths():
    shared = "../" + "shared"
    work = re.compile(r"(?<![\w.~/-])/" + "work" + r"(?![\w-])")
    names = repository_markdown()
    bad = 0
    for name in names:
        for n, line in enumerate(read(os.path.join(REPO, name)).split("\n"), 1):
            if shared in line or work.search(line):
                what = shared if shared in line else "an absolute /" + "work path"
                fail(f"paths: {name}:{n}: refers to {what}: {line.strip()[:120]}")
                bad += 1
    if not bad:
        print(f"ok   paths: {len(names)} markdown files name no machine-local path", flush=True)


def scratch_root(ige):
    """A folder that stands for the repository root (see the module's docstring)."""
    d = tempfile.mkdtemp(prefix="ige-docs-")
    build = os.path.dirname(os.path.abspath(ige))
    for name in sorted(os.listdir(REPO)):
        if name in OUTPUT_DIRS:
            continue
        os.symlink(build if name == "build" else os.path.join(REPO, name), os.path.join(d, name))
    if not os.path.exists(os.path.join(d, "build")):
        os.symlink(build, os.path.join(d, "build"))
    return d


def run_block(cwd, script, label):
    with tempfile.NamedTemporaryFile("w", suffix=".sh", delete=False) as f:
        f.write(script)
    t0 = time.monotonic()
    p = subprocess.Popen(["bash", "-e", f.name], cwd=cwd, stdin=subprocess.DEVNULL,
                         stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                         start_new_session=True)
    try:
        out, _ = p.communicate(timeout=BLOCK_LIMIT_S)
        rc = p.returncode
    except subprocess.TimeoutExpired:
        os.killpg(p.pid, signal.SIGKILL)
        out, _ = p.communicate()
        rc = None
    finally:
        os.unlink(f.name)
    dt = time.monotonic() - t0
    if rc == 0:
        print(f"ok   blocks: {label} ({dt:.1f} s)", flush=True)
        return
    tail = "\n".join("    " + x for x in out.rstrip().split("\n")[-30:])
    why = f"ran past its {BLOCK_LIMIT_S} s limit" if rc is None else f"exited {rc}"
    fail(f"blocks: {label} {why} after {dt:.1f} s; its output's end:\n{tail}")


def check_blocks(ige):
    has_python = os.path.isdir(os.path.join(os.path.dirname(os.path.abspath(ige)), "python", "ige"))
    count = 0
    for path in md_files(["README.md", ("docs", True)]):
        runnable = [(first + 1, body) for first, _, info, body in blocks(read(path))
                    if info == "sh test"]
        if not runnable:
            continue
        cwd = scratch_root(ige)
        try:
            for line, body in runnable:
                label = f"{rel(path)}:{line}"
                if "build/python" in body and not has_python:
                    print(f"skip blocks: {label} (this build has no Python module)", flush=True)
                    continue
                count += 1
                run_block(cwd, body, label)
        finally:
            shutil.rmtree(cwd, ignore_errors=True)
    if not count:
        print("ok   blocks: no `sh test` block to run", flush=True)


def main():
    if len(sys.argv) != 2:
        sys.exit("usage: test_docs.py path/to/ige")
    ige = os.path.abspath(sys.argv[1])
    if not os.access(ige, os.X_OK):
        sys.exit(f"test_docs.py: {sys.argv[1]} is not an executable")
    t0 = time.monotonic()
    check_cli(ige)
    check_links()
    check_paths()
    check_blocks(ige)
    print(f"test_docs.py: {len(failures)} failures, {time.monotonic() - t0:.1f} s")
    sys.exit(1 if failures else 0)


if __name__ == "__main__":
    main()
