"""`ige render` end to end: DeepSea frames (names, count, colours at cell centres), the oracle
reaching the goal, ROMAN's --poses against rollout's positions, and the bad-input errors (frame size, output folder, policy, PNG options).
Frames are read back with matplotlib's PNG reader, independent of the libpng writer under test.
Usage: test_render.py PATH_TO_IGE
"""
import json
import os
import resource
import signal
import subprocess
import sys
import tempfile

import matplotlib

matplotlib.use("Agg")
import matplotlib.image as mpimg  # noqa: E402

IGE = sys.argv[1]
failures = []


def check(cond, msg):
    if not cond:
        failures.append(msg)
        print("FAIL:", msg)


def run(*args):
    return subprocess.run([IGE, "render", *args], capture_output=True, text=True, timeout=120)


def rgb255(img, x, y):
    return tuple(int(round(v * 255)) for v in img[y, x, :3])


def blue(p):
    return p[2] > 180 and p[0] < 80 and p[1] < 120


def green(p):
    return p[1] > 130 and p[0] < 80 and p[2] < 100


def red(p):
    return p[0] > 180 and p[1] < 80 and p[2] < 80


def light(p):
    return min(p) > 200


def cell(img, n, row, col):
    # Square cells: the grid fills the frame's shorter side, centred along the longer one.
    h, w = img.shape[:2]
    size = min(w, h)
    x0, y0 = (w - size) / 2, (h - size) / 2
    return rgb255(img, int(x0 + (col + 0.5) * size / n), int(y0 + (row + 0.5) * size / n))


with tempfile.TemporaryDirectory() as tmp:
    # The check: at least 7 frames; first frame's top-left blue, bottom-right green,
    # bottom-left red.
    out = os.path.join(tmp, "random")
    r = run("--scene", "deepsea", "--variant", "paper", "--size", "8", "--policy", "random",
            "--episodes", "1", "--width", "256", "--height", "256", "--out", out)
    check(r.returncode == 0, f"render exits 0, got {r.returncode}: {r.stderr}")
    files = sorted(os.listdir(out)) if os.path.isdir(out) else []
    check(len(files) >= 7, f"at least 7 frames, got {len(files)}")
    check(files == [f"ep000_t{t:06d}.png" for t in range(8)], f"frame names in order: {files}")
    check(r.stdout.count("\n") == 1 and os.path.abspath(out) in r.stdout,
          f"one line saying where the frames went: {r.stdout!r}")
    first = mpimg.imread(os.path.join(out, files[0]))
    check(first.shape[:2] == (256, 256), f"256 x 256 frame, got {first.shape}")
    check(blue(cell(first, 8, 0, 0)), f"top-left cell centre blue: {cell(first, 8, 0, 0)}")
    check(green(cell(first, 8, 7, 7)), f"bottom-right green: {cell(first, 8, 7, 7)}")
    check(red(cell(first, 8, 7, 0)), f"bottom-left red: {cell(first, 8, 7, 0)}")
    check(light(cell(first, 8, 3, 4)), f"an open cell light: {cell(first, 8, 3, 4)}")
    # In every frame the agent is in row t, and exactly one cell centre is blue.
    for t, f in enumerate(files):
        img = mpimg.imread(os.path.join(out, f))
        blues = [(row, col) for row in range(8) for col in range(8) if blue(cell(img, 8, row, col))]
        check(len(blues) == 1 and blues[0][0] == t, f"frame {t}: one blue cell in row {t}: {blues}")

    # The oracle of bsuite's variant (random action mapping) reaches the goal; --every 3 keeps
    # t = 0, 3, 6 and the last step; two episodes.
    out = os.path.join(tmp, "oracle")
    r = run("--scene", "deepsea", "--variant", "bsuite", "--size", "8", "--policy", "oracle",
            "--episodes", "2", "--every", "3", "--width", "64", "--height", "48", "--out", out)
    check(r.returncode == 0, f"oracle render exits 0: {r.stderr}")
    files = sorted(os.listdir(out)) if os.path.isdir(out) else []
    want = [f"ep{e:03d}_t{t:06d}.png" for e in range(2) for t in (0, 3, 6, 8)]
    check(files == want, f"--every 3 frames {files}")
    if files == want:
        last = mpimg.imread(os.path.join(out, "ep000_t000008.png"))
        check(last.shape[:2] == (48, 64), f"64 x 48 frame, got {last.shape}")
        check(blue(cell(last, 8, 7, 7)), f"oracle ends on the goal: {cell(last, 8, 7, 7)}")

    # A trained checkpoint (a short `ige train` run that solves DeepSea 8) drives the frames; a
    # checkpoint for another scene setup is refused.
    run_dir = os.path.join(tmp, "run")
    t = subprocess.run([IGE, "train", "--scene", "deepsea", "--size", "8", "--method", "rl",
                        "--env-steps", "20000", "--envs", "64", "--threads", "1", "--evals", "2",
                        "--out", run_dir, "--quiet"], capture_output=True, text=True, timeout=300)
    check(t.returncode == 0, f"ige train for the checkpoint: {t.stderr}")
    if t.returncode == 0:
        out = os.path.join(tmp, "ckpt")
        r = run("--scene", "deepsea", "--size", "8", "--policy", "checkpoint", "--checkpoint",
                run_dir, "--width", "64", "--height", "64", "--out", out)
        check(r.returncode == 0, f"checkpoint render: {r.stderr}")
        files = sorted(os.listdir(out)) if os.path.isdir(out) else []
        check(len(files) == 8, f"checkpoint episode of 8 frames: {files}")
        if files:
            last = mpimg.imread(os.path.join(out, files[-1]))
            check(blue(cell(last, 8, 7, 7)), "the trained policy ends on the goal")
        for extra in (["--size", "16"], ["--variant", "bsuite"]):
            out = os.path.join(tmp, "ckpt_bad")
            r = run("--scene", "deepsea", *extra, "--policy", "checkpoint", "--checkpoint", run_dir,
                    "--out", out)
            check(r.returncode == 2 and "--checkpoint" in r.stderr,
                  f"checkpoint for another scene {extra}: {r.returncode} {r.stderr!r}")
            check(not os.path.exists(out), f"{extra}: nothing written for a mismatched checkpoint")
    r = run("--scene", "deepsea", "--policy", "checkpoint", "--checkpoint", os.path.join(tmp, "no"),
            "--out", os.path.join(tmp, "ckpt_none"))
    check(r.returncode == 2 and "--checkpoint" in r.stderr, f"missing checkpoint: {r.stderr!r}")
    r = run("--scene", "deepsea", "--policy", "checkpoint", "--out", os.path.join(tmp, "x"))
    check(r.returncode == 2 and "--checkpoint" in r.stderr, f"--policy checkpoint alone: {r.stderr!r}")

    # ROMAN: the oracle's case-1 episode, frames named by physics step (one per 1 s decision: 400
    # steps of the default kinematic arm's 400 Hz), with the vision camera's view and id image
    # beside each frame.
    out = os.path.join(tmp, "roman")
    r = run("--scene", "roman", "--case", "1", "--policy", "oracle", "--width", "160",
            "--height", "120", "--vision-debug", "--out", out)
    check(r.returncode == 0, f"roman render: {r.stderr}")
    files = sorted(f for f in os.listdir(out) if f.endswith(".png")) if os.path.isdir(out) else []
    check(len(files) >= 2 and files[0] == "ep000_t000000.png" and
          all(f == f"ep000_t{400 * i:06d}.png" for i, f in enumerate(files)),
          f"roman frames every 400 physics steps: {files}")
    if len(files) >= 2:
        a = mpimg.imread(os.path.join(out, files[0]))
        b = mpimg.imread(os.path.join(out, files[-1]))
        bg = a[0, 0, :3]
        covered = (abs(a[:, :, :3] - bg).max(axis=2) > 2 / 255).mean()
        changed = (abs(a[:, :, :3] - b[:, :, :3]).max(axis=2) > 2 / 255).mean()
        check(covered > 0.3, f"roman frame not blank: {covered:.2f} of pixels drawn")
        check(changed > 0.01, f"roman frames change over the episode: {changed:.3f}")
        vis = sorted(os.listdir(os.path.join(out, "vision")))
        check(len(vis) == 2 * len(files) and vis[0] == "ep000_t000000_ids.png",
              f"vision debug frames: {vis[:4]}")
    r = run("--scene", "roman", "--every", "0", "--out", os.path.join(tmp, "roman_bad"))
    check(r.returncode == 2 and "--every" in r.stderr, f"roman --every 0: {r.stderr!r}")
    check(not os.path.exists(os.path.join(tmp, "roman_bad")), "roman --every 0: no folder made")

    # --epsilon: the exploring oracle's episode is `ige rollout`'s, decision for decision (seed 2
    # of case 1 at 0.5: 50 decisions, the plain oracle's 4), so a frame for each and the first.
    out = os.path.join(tmp, "roman_eps")
    r = run("--scene", "roman", "--case", "1", "--policy", "oracle", "--epsilon", "0.5",
            "--seed", "2", "--width", "32", "--height", "24", "--out", out)
    check(r.returncode == 0, f"roman --epsilon render: {r.stderr}")
    rows = subprocess.run([IGE, "rollout", "--scene", "roman", "--case", "1", "--policy", "oracle",
                           "--epsilon", "0.5", "--seed", "2", "--json"], capture_output=True,
                          text=True, timeout=120).stdout.splitlines()
    rows = [json.loads(x) for x in rows if x.startswith("{")]
    files = sorted(os.listdir(out)) if os.path.isdir(out) else []
    check(len(rows) > 4 and len(files) == len(rows) + 1,
          f"--epsilon 0.5: one frame per rollout decision and the first: {len(files)} frames, "
          f"{len(rows)} decisions")
    # --poses: the same episode's moving shapes per frame; the vial's row at the end of each
    # decision is where rollout says it is, the last frame's (the state before the env's reset)
    # where the final observation has it (values 20-22: the vial's position, no gating noise).
    poses = os.path.join(tmp, "poses.csv")
    r = run("--scene", "roman", "--case", "1", "--policy", "oracle", "--epsilon", "0.5",
            "--seed", "2", "--width", "32", "--height", "24", "--poses", poses)
    check(r.returncode == 0, f"roman --poses render: {r.stderr}")
    vial = {}
    if os.path.exists(poses):
        with open(poses) as f:
            header = f.readline().strip()
            check(header == "episode,clock,object,shape,x,y,z,qx,qy,qz,qw", f"--poses: {header}")
            for line in f:
                c = line.strip().split(",")
                if c[2] == "vial":
                    vial[int(c[1])] = [float(v) for v in c[4:7]]
    check(len(vial) == len(rows) + 1, f"--poses: a vial row per frame: {len(vial)} for "
          f"{len(rows)} decisions")
    want = [row["true_pos"]["vial"] for row in rows[:-1]] + [rows[-1]["obs"][20:23]]
    far = [i for i, w in enumerate(want)
           if any(abs(a - b) > 1e-5 for a, b in zip(vial.get(400 * (i + 1), [9] * 3), w))]
    check(not far, f"--poses: the vial where rollout has it after each decision: off at {far[:5]}")
    r = run("--scene", "roman", "--case", "1", "--poses", os.path.join(tmp, "poses.txt"))
    check(r.returncode == 2 and "--poses" in r.stderr and
          not os.path.exists(os.path.join(tmp, "poses.txt")), f"--poses x.txt: {r.stderr!r}")
    r = run("--scene", "roman", "--case", "1", "--poses", os.path.join(tmp, "no", "p.csv"))
    check(r.returncode == 2 and "does not exist" in r.stderr,
          f"--poses in a missing folder: {r.returncode} {r.stderr!r}")
    for bad, what in ((["--policy", "random", "--epsilon", "0.5"], "--epsilon"),
                      (["--policy", "oracle", "--epsilon", "1.5"], "--epsilon")):
        r = run("--scene", "roman", "--case", "1", *bad, "--out", os.path.join(tmp, "eps_bad"))
        check(r.returncode == 2 and what in r.stderr, f"render {bad}: {r.returncode} {r.stderr!r}")
        check(not os.path.exists(os.path.join(tmp, "eps_bad")), f"render {bad}: no folder made")

    # --hud true draws text over the frames: they differ from --hud false's, and step to step.
    hud, plain = os.path.join(tmp, "hud"), os.path.join(tmp, "plain")
    for d, flag in ((hud, "true"), (plain, "false")):
        r = run("--scene", "deepsea", "--size", "8", "--policy", "oracle", "--width", "160",
                "--height", "120", "--hud", flag, "--out", d)
        check(r.returncode == 0, f"--hud {flag}: {r.stderr}")
    if os.path.isdir(hud) and os.path.isdir(plain):
        names = sorted(os.listdir(hud))
        check(names == sorted(os.listdir(plain)) and len(names) == 8, f"hud frames {names}")
        imgs = [mpimg.imread(os.path.join(hud, f)) for f in names]
        for f, img in zip(names, imgs):
            other = mpimg.imread(os.path.join(plain, f))
            check((abs(img - other).max(axis=2) > 2 / 255).mean() > 0.01, f"{f}: HUD drawn")
        for a, b, f in zip(imgs, imgs[1:], names[1:]):
            top = (abs(a[:30] - b[:30]).max(axis=2) > 2 / 255).mean()
            check(top > 0.001, f"{f}: the HUD's text changes step to step ({top})")
    r = run("--scene", "deepsea", "--hud", "maybe", "--out", os.path.join(tmp, "hud_bad"))
    check(r.returncode == 2 and "--hud" in r.stderr, f"--hud maybe: {r.stderr!r}")

    # A trained ROMAN policy filmed with no scene flags: the run's (a non-default physics rate,
    # 200 Hz, so one decision is 200 steps) come from RUN/config.json, the command says so and
    # names the arm model, and --every 100 gives a frame every 100 physics steps, inside
    # decisions.
    roman_run = os.path.join(tmp, "roman-run")
    t = subprocess.run([IGE, "train", "--scene", "roman", "--case", "1", "--arm", "kinematic",
                        "--perception", "truth", "--episode-s", "3", "--physics-hz", "200",
                        "--env-steps", "32", "--envs", "2", "--eval-envs", "1", "--evals", "1",
                        "--rollout-steps", "16", "--out", roman_run, "--quiet"],
                       capture_output=True, text=True, timeout=300)
    check(t.returncode == 0, f"roman train for the checkpoint: {t.stderr}")
    if t.returncode == 0:
        out = os.path.join(tmp, "roman-ckpt")
        r = run("--policy", "checkpoint", "--checkpoint", roman_run, "--every", "100",
                "--width", "64", "--height", "48", "--out", out)
        check(r.returncode == 0, f"roman checkpoint render: {r.stderr}")
        check("config.json" in r.stdout and "arm model: kinematic" in r.stdout and
              "--physics-hz 200" in r.stdout, f"says which flags it used: {r.stdout!r}")
        files = sorted(os.listdir(out)) if os.path.isdir(out) else []
        want = [f"ep000_t{100 * i:06d}.png" for i in range(7)]  # 3 s at 200 Hz
        check(files == want, f"a frame every 100 physics steps of the run's 200 Hz: {files}")
    for extra, flag in ((["--vision-debug"], "--vision-debug"), (["--fov", "30"], "--fov")):
        r = run("--scene", "deepsea", *extra, "--out", os.path.join(tmp, "ds_bad"))
        check(r.returncode == 2 and flag in r.stderr, f"deepsea {extra}: {r.stderr!r}")
        check(not os.path.exists(os.path.join(tmp, "ds_bad")), f"deepsea {extra}: no folder made")
    # A camera placed by the flags gives another picture of the same start state.
    out = os.path.join(tmp, "roman_cam")
    r = run("--scene", "roman", "--case", "1", "--policy", "oracle", "--width", "160",
            "--height", "120", "--camera-pos", "1.8,0.9,1.4", "--camera-target", "0.5,0,0.4",
            "--fov", "60", "--every", "100000", "--out", out)
    check(r.returncode == 0, f"roman with camera flags: {r.stderr}")
    if r.returncode == 0 and files:
        c = mpimg.imread(os.path.join(out, "ep000_t000000.png"))
        d = mpimg.imread(os.path.join(tmp, "roman", "ep000_t000000.png"))
        check((abs(c - d).max(axis=2) > 2 / 255).mean() > 0.1, "camera flags move the camera")

    # Bad input: one line on stderr naming the flag, exit 2, nothing written.
    blocker = os.path.join(tmp, "a_file")
    open(blocker, "w").close()
    bad = [
        (["--width", "0"], "--width"),
        (["--width", "8193"], "--width"),
        (["--height", "0"], "--height"),
        (["--height", "9000"], "--height"),
        (["--policy", "greedy"], "--policy"),
        (["--episodes", "0"], "--episodes"),
        (["--every", "0"], "--every"),
        (["--png-level", "12"], "--png-level"),
        (["--png-filter", "best"], "--png-filter"),
        (["--camera-pos", "1,2"], "--camera-pos"),
        (["--size", "0"], "--size"),
    ]
    for extra, flag in bad:
        out = os.path.join(tmp, "bad")
        r = run("--scene", "deepsea", "--out", out, *extra)
        check(r.returncode == 2, f"{extra}: exit 2, got {r.returncode}")
        check(flag in r.stderr and r.stderr.count("\n") == 1, f"{extra}: one line naming {flag}: "
              f"{r.stderr!r}")
        check(not os.path.exists(out), f"{extra}: no output folder made")
    # An output folder that cannot be created (under a file).
    r = run("--scene", "deepsea", "--out", os.path.join(blocker, "frames"))
    check(r.returncode != 0 and "--out" in r.stderr, f"uncreatable --out: {r.returncode} {r.stderr!r}")
    # A disk that fills up mid-frame (a 3000-byte file size limit; a 640 x 480 DeepSea frame is
    # about 5.6 KB): exit 1 naming the file, and no PNG, whole or partial, nor temporary left.
    def small_files():
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # write() then fails with EFBIG
        resource.setrlimit(resource.RLIMIT_FSIZE, (3000, 3000))

    # Not under TSan: its runtime dies of SIGBUS in its own shadow memory under a 3000-byte
    # RLIMIT_FSIZE, in libLLVM's static initialisers before ige's main runs (gdb, 17 December).
    if os.environ.get("IGE_SANITIZE") == "thread":
        print("SKIPPED the full-disk check: a TSan build cannot start under RLIMIT_FSIZE 3000")
    else:
        full = os.path.join(tmp, "full")
        os.mkdir(full)
        r = subprocess.run([IGE, "render", "--scene", "deepsea", "--width", "640", "--height",
                            "480", "--out", full], capture_output=True, text=True, timeout=60,
                           preexec_fn=small_files)
        check(r.returncode == 1 and "cannot write" in r.stderr and "ep000_t000000.png" in r.stderr,
              f"full disk: exit 1 naming the frame: {r.returncode} {r.stderr!r}")
        check(os.listdir(full) == [], f"full disk: nothing left behind: {os.listdir(full)}")

    # A folder that exists but cannot be written: an error, no PNG, no temporary left as a PNG.
    # Root writes anywhere, so as root the command runs as the unprivileged user nobody.
    ro = os.path.join(tmp, "ro")
    os.mkdir(ro, 0o555)
    as_user = None
    if os.geteuid() == 0:
        os.chmod(tmp, 0o755)  # nobody must reach the folder to be refused by it

        def as_user():
            os.setgid(65534)
            os.setuid(65534)
    r = subprocess.run([IGE, "render", "--scene", "deepsea", "--out", ro], capture_output=True,
                       text=True, timeout=300, preexec_fn=as_user)
    check(r.returncode == 1 and "cannot write" in r.stderr, f"read-only --out: {r.stderr!r}")
    check(os.listdir(ro) == [], "nothing left in a read-only folder")

# `ige bench render`: one JSON row with frames/s and the shares of the frame time.
import json  # noqa: E402

r = subprocess.run([IGE, "bench", "render", "--scene", "deepsea", "--size", "8", "--width", "64",
                    "--height", "48", "--frames", "5", "--json"], capture_output=True, text=True,
                   timeout=120)
check(r.returncode == 0, f"bench render exits 0: {r.stderr}")
if r.returncode == 0:
    row = json.loads(r.stdout)
    check(row["frames_per_s"] > 0 and row["frames"] == 5, f"bench row: {row}")
    shares = row["draw_share"] + row["png_share"] + row["geometry_share"]
    check(abs(shares - 1) < 1e-6, f"shares sum to 1: {shares}")
    check(row["png_bytes"] > 0 and "Core Profile" in row["gl"], f"bench row: {row}")
for extra, flag in ((["--width", "0"], "--width"), (["--height", "8193"], "--height"),
                    (["--frames", "0"], "--frames"), (["--png-level", "-1"], "--png-level")):
    r = subprocess.run([IGE, "bench", "render", "--scene", "deepsea", *extra],
                       capture_output=True, text=True, timeout=60)
    check(r.returncode == 2 and flag in r.stderr, f"bench {extra}: {r.returncode} {r.stderr!r}")

if failures:
    print(f"{len(failures)} failure(s)")
    sys.exit(1)
print("ok")
