"""The ige Python module: Gymnasium 0.29's env checker on every env id, the vector env's buffers
(the same memory every step), its values against `ige rollout`, its auto-reset against
Gymnasium's SyncVectorEnv over single envs, an unmodified Gymnasium script, and bad input.

Usage: test_module.py BUILD_PYTHON_DIR IGE_BINARY. Gymnasium comes from ../shared/vendor when it
is not installed (tests only: the module itself works without it).
"""
import copy
import json
import os
import pickle
import subprocess
import sys
import warnings

PYDIR, IGE = os.path.abspath(sys.argv[1]), os.path.abspath(sys.argv[2])
ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def find_vendor():
    """The vendored Gymnasium: $IGE_GYMNASIUM_PATH, ../shared/vendor beside this checkout, or
    beside the checkout this one was cloned from (CI's clean clone)."""
    cands = [os.environ.get("IGE_GYMNASIUM_PATH", ""),
             os.path.join(ROOT, "..", "shared", "vendor", "gymnasium-0.29.1")]
    try:
        origin = subprocess.run(["git", "-C", ROOT, "remote", "get-url", "origin"],
                                capture_output=True, text=True).stdout.strip()
        if origin and os.path.isdir(origin):
            cands.append(os.path.join(origin, "..", "shared", "vendor", "gymnasium-0.29.1"))
    except OSError:
        pass
    for c in cands:
        if c and os.path.isfile(os.path.join(c, "gymnasium", "__init__.py")):
            return os.path.abspath(c)
    return ""


VENDOR = find_vendor()
failures = []


def check(cond, msg):
    if not cond:
        failures.append(msg)
        print("FAIL:", msg)


def raises(exc, fn, *words):
    try:
        fn()
    except exc as e:
        for w in words:
            check(w in str(e), f"{exc.__name__} names {w!r}: {e}")
        return
    except Exception as e:  # noqa: BLE001
        check(False, f"expected {exc.__name__}, got {type(e).__name__}: {e}")
        return
    check(False, f"expected {exc.__name__}, nothing raised")


def run_py(code, with_gym):
    paths = [PYDIR] + ([VENDOR] if with_gym else [])
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(paths))
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env,
                          timeout=600)


# 1. Without Gymnasium: the module and its vector env work with plain spaces.
p = run_py("import importlib.util, sys\n"
           "if importlib.util.find_spec('gymnasium'): print('has-gym'); sys.exit(0)\n"
           "import ige, numpy as np\n"
           "e = ige.vector.make('ige:DeepSea-v0', num_envs=3, size=5)\n"
           "o, _ = e.reset(seed=0)\n"
           "o, r, t, u, i = e.step(np.ones(3, dtype=np.int32))\n"
           "print(type(e.single_action_space).__module__, e.single_action_space.n, o.shape)\n",
           with_gym=False)
check(p.returncode == 0, f"import without gymnasium: {p.stderr}")
if "has-gym" not in p.stdout:
    check(p.stdout.split() == ["ige.spaces", "2", "(3,", "4)"] or "ige.spaces 2" in p.stdout,
          f"plain spaces without gymnasium: {p.stdout!r}")

sys.path[:0] = [PYDIR] + ([VENDOR] if VENDOR else [])
import numpy as np  # noqa: E402
try:
    import gymnasium as gym  # noqa: E402
    from gymnasium.utils.env_checker import check_env  # noqa: E402
except ImportError:
    gym = None
    print("SKIPPED the Gymnasium checks (2, 5, 6): Gymnasium is not installed and the vendored "
          "copy was not found; set IGE_GYMNASIUM_PATH to shared/vendor/gymnasium-0.29.1")
import ige  # noqa: E402

FAST_ROMAN = dict(arm="kinematic", perception="truth", case=1, episode_s=6)

# 2. The env checker, with every warning it gives counted.
for env_id, kw in (("ige:DeepSea-v0", {"size": 8}), ("ige:DeepSeaBsuite-v0", {"size": 8}),
                   ("ige:Roman-v0", {"arm": "kinematic"})) if gym else ():
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        env = gym.make(env_id, render_mode="rgb_array", **kw)
        try:
            check_env(env.unwrapped)
        except Exception as e:  # noqa: BLE001
            check(False, f"check_env({env_id}): {type(e).__name__}: {e}")
    msgs = [str(w.message) for w in caught]
    check(not msgs, f"check_env({env_id}) warned: {msgs}")
    check(isinstance(env.action_space, gym.spaces.Discrete) and
          isinstance(env.observation_space, gym.spaces.Box), f"{env_id}: Gymnasium spaces")

# render(): an RGB frame from the OSMesa renderer, of the size asked, that shows the state.
e = ige.make("DeepSea-v0", render_mode="rgb_array", size=8, width=64, height=48)
e.reset(seed=0)
f0 = e.render()
check(f0.shape == (48, 64, 3) and f0.dtype == np.uint8 and len(np.unique(f0.reshape(-1, 3), axis=0)) > 2,
      f"render: a 48 x 64 RGB frame with content: {f0.shape} {f0.dtype}")
e.step(1)
check(not np.array_equal(f0, e.render()), "render: the frame follows the state")
check(ige.make("DeepSea-v0", size=8).render() is None, "render without render_mode: None")
# ige.record: the env's frames through the video encoder, decoded back (frames, size, codec).
import tempfile as _tf
with _tf.TemporaryDirectory() as vd:
    for ext, codec in (("gif", "gif"), ("mp4", "h264")):
        path = os.path.join(vd, "ep." + ext)
        rec = ige.record(e, path, episodes=2, policy=lambda o: 1, fps=4)
        got = ige._ige.read_video(path)
        # The always-right policy solves DeepSea 8 in 7 steps: 8 frames an episode (the reset's
        # and one per step).
        check(rec["frames"] == 16 and rec["successes"] == 2 and got["frames"] == 16 and
              (got["width"], got["height"]) == (64, 48) and got["codec"] == codec,
              f"record {ext}: {rec} decoded {got}")
    raises(ValueError, lambda: ige.record(e, os.path.join(vd, "ep.avi")), ".mp4", ".gif")
    check(not os.path.exists(os.path.join(vd, "ep.avi")), "a refused video leaves no file")
    raises(ValueError, lambda: ige.record(ige.make("DeepSea-v0", size=8), "x.gif"), "rgb_array")
# progress: the rows kept on the optimal path / N (DeepSea 5, the paper's variant: left at row 2)
pe = ige.make("DeepSea-v0", size=5)
pe.reset(seed=0)
for a in (1, 1, 0, 1):
    _, _, term, _, pinfo = pe.step(a)
check(term and abs(pe.unwrapped._h.progress(0) - 3 / 5) < 1e-12 and not pinfo["is_success"],
      f"progress after the episode: {pe.unwrapped._h.progress(0)}")
raises_later = lambda: ige.make("DeepSea-v0", render_mode="human")  # noqa: E731

# 3. The vector env's buffers: the same memory every step and after a reset; read-only views.
v = ige.vector.make("ige:DeepSea-v0", num_envs=64, threads=2, size=8)
check(gym is None or isinstance(v, gym.vector.VectorEnv), "a gymnasium.vector.VectorEnv")
obs, _ = v.reset(seed=3)
ptrs = [a.__array_interface__["data"][0] for a in (obs,)]
for t in range(20):
    obs2, rew, term, trunc, info = v.step(np.random.default_rng(t).integers(2, size=64))
    check(obs2.__array_interface__["data"][0] == ptrs[0], f"step {t}: the observation moved")
    check(obs2 is obs or np.shares_memory(obs2, obs), f"step {t}: not the same buffer")
obs3, _ = v.reset(seed=4)
check(obs3.__array_interface__["data"][0] == ptrs[0], "reset: the observation moved")
check(not obs.flags.writeable, "the views are read-only")
check(rew.dtype == np.float32 and term.dtype == np.bool_, f"dtypes {rew.dtype} {term.dtype}")

# 4. Values: the vector env's env 0 against `ige rollout` (ROMAN: its rows carry `obs`).
actions = [0, 0, 1, 1, 6, 2]
rows = [json.loads(l) for l in subprocess.run(
    [IGE, "rollout", "--scene", "roman", "--arm", "kinematic", "--perception", "truth", "--case",
     "1", "--seed", "5", "--actions", ",".join(map(str, actions)), "--json"],
    capture_output=True, text=True, check=True).stdout.splitlines() if l.strip()]
r = ige.vector.make("ige:Roman-v0", num_envs=2, threads=2, arm="kinematic", perception="truth",
                    case=1)
r.reset(seed=[5, 9])
for t, a in enumerate(actions):
    if t >= len(rows):
        break
    o, rew, term, trunc, info = r.step(np.array([a, 0]))
    got = info["final_observation"][0] if term[0] or trunc[0] else o[0]
    if "obs" in rows[t]:
        check(np.allclose(got, np.array(rows[t]["obs"], dtype=np.float32), atol=1e-5),
              f"roman step {t}: obs differs from ige rollout")
    check(float(rew[0]) == rows[t]["reward"] and bool(term[0]) == rows[t]["terminated"],
          f"roman step {t}: reward/terminated {rew[0]} {term[0]} vs {rows[t]}")

# 5. Auto-reset: against SyncVectorEnv over the same single envs, step for step.
for env_id, kw, steps in (("ige:DeepSeaBsuite-v0", {"size": 6}, 60),
                          ("ige:Roman-v0", FAST_ROMAN, 14)) if gym else ():
    n = 3
    ours = ige.vector.make(env_id, num_envs=n, threads=2, **kw)
    ref = gym.vector.SyncVectorEnv([lambda: gym.make(env_id, **kw) for _ in range(n)])
    a_obs, _ = ours.reset(seed=11)
    b_obs, _ = ref.reset(seed=11)
    check(np.array_equal(a_obs, b_obs), f"{env_id}: reset observations")
    rng = np.random.default_rng(2)
    ends = 0
    for t in range(steps):
        act = rng.integers(ours.single_action_space.n, size=n)
        a = ours.step(act)
        b = ref.step(act)
        same = (np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1]) and
                np.array_equal(a[2], b[2]) and np.array_equal(a[3], b[3]))
        check(same, f"{env_id} step {t}: obs/reward/terminated/truncated differ")
        check(set(a[4]) == set(b[4]), f"{env_id} step {t}: info keys {set(a[4])} vs {set(b[4])}")
        if "final_observation" in b[4]:
            ends += int(b[4]["_final_observation"].sum())
            check(np.array_equal(a[4]["_final_observation"], b[4]["_final_observation"]),
                  f"{env_id} step {t}: final masks")
            for i in np.flatnonzero(b[4]["_final_observation"]):
                check(np.array_equal(a[4]["final_observation"][i], b[4]["final_observation"][i]),
                      f"{env_id} step {t}: final_observation {i}")
                check(a[4]["final_info"][i] == b[4]["final_info"][i],
                      f"{env_id} step {t}: final_info {i}")
    check(ends >= 2, f"{env_id}: episodes ended within the test ({ends})")
    ref.close()

# The final_* entries: an env's row stays as it was until its next episode ends; None where no
# episode ended; the info dicts are shared, read-only, and copy / pickle as plain dicts.
vb = ige.vector.make("ige:DeepSeaBsuite-v0", num_envs=4, size=6)
vb.reset(seed=3)
kept, held, infos, nones = {}, 0, 0, 0
rng = np.random.default_rng(5)
for t in range(80):
    if t in (2, 5):  # DeepSea's episodes all last N steps: restart envs 0 and 1 out of step
        vb._h.reset_next(t // 5)
    _, _, te, tr, info = vb.step(rng.integers(2, size=4))
    for i, (entry, saved) in list(kept.items()):
        if te[i] or tr[i]:
            del kept[i]  # overwritten now, as documented
        else:
            held += 1
            check(np.array_equal(entry, saved), f"final_observation of env {i} changed at step {t}")
    if "final_observation" not in info:
        continue
    for i in range(4):
        if info["_final_observation"][i]:
            e = info["final_observation"][i]
            check(not e.flags.writeable, "final_observation entries are read-only")
            kept[i] = (e, e.copy())
        else:
            nones += 1
            check(info["final_observation"][i] is None and info["final_info"][i] is None,
                  f"step {t}: entries of env {i}, whose episode did not end")
    d = info["final_info"][np.flatnonzero(info["_final_info"])[0]]
    raises(TypeError, lambda: d.__setitem__("x", 1), "read-only")
    raises(TypeError, lambda: d.update(x=1), "read-only")
    check(copy.deepcopy(d) == d and type(copy.deepcopy(d)) is dict and
          pickle.loads(pickle.dumps(d)) == d, "final_info entries copy as plain dicts")
    m = dict(d)
    m["x"] = 1
    infos += 1
check(held >= 10 and infos >= 15 and nones >= 10,
      f"final_* entries checked: {held} held, {infos} infos, {nones} None")

# final_info=False: no final_* entries; the same rows through the views.
full = ige.vector.make("ige:DeepSea-v0", num_envs=5, size=4)
lean = ige.vector.make("ige:DeepSea-v0", num_envs=5, size=4, final_info=False)
full.reset(seed=1)
lean.reset(seed=1)
seen = 0
for t in range(12):
    act = np.random.default_rng(t).integers(2, size=5)
    f = full.step(act)
    g = lean.step(act)
    check(g[4] == {}, f"final_info=False: info {g[4]}")
    if "final_info" in f[4]:
        for i in np.flatnonzero(f[4]["_final_info"]):
            seen += 1
            check(np.array_equal(lean.final_observations[i], f[4]["final_observation"][i]) and
                  bool(lean.successes[i]) == f[4]["final_info"][i]["is_success"],
                  f"final_info=False step {t}: views differ from the info of env {i}")
check(seen >= 5, f"final_info=False: episodes ended ({seen})")

# The bench's C++ side (cpp_loop): the same env stepped in C++ over the same actions reaches the
# same state as stepping it from Python; a bad batch is a ValueError.
pool = np.random.default_rng(9).integers(2, size=(5, 64)).astype(np.int32)
a_env = ige.vector.make("ige:DeepSea-v0", num_envs=64, threads=2, size=8)
b_env = ige.vector.make("ige:DeepSea-v0", num_envs=64, threads=2, size=8)
a_env.reset(seed=11), b_env.reset(seed=11)
check(a_env._h.cpp_loop(pool, 23) > 0, "cpp_loop: seconds")
for s in range(23):
    b_env._h.step(pool[s % 5])
check(a_env._h.state_hash() == b_env._h.state_hash(), "cpp_loop: the state of 23 Python steps")
raises(ValueError, lambda: a_env._h.cpp_loop(pool[:, :3], 1), "shape")
raises(ValueError, lambda: a_env._h.cpp_loop(pool + 1, 1), "outside Discrete(2)")

# 6. An unmodified Gymnasium script (it does not import ige).
if gym:
    p = subprocess.run([sys.executable, os.path.join(ROOT, "tests", "python", "gym_script.py"),
                        "ige:DeepSea-v0", "size=6"], capture_output=True, text=True, timeout=300,
                       env=dict(os.environ, PYTHONPATH=os.pathsep.join([PYDIR, VENDOR])))
    check(p.returncode == 0 and "episodes=" in p.stdout and "obs_shape=(4," in p.stdout,
          f"gym_script: {p.returncode} {p.stdout} {p.stderr[-500:]}")

# 7. Bad input: ValueError / TypeError naming the key, nothing crashes.
raises(ValueError, lambda: ige.vector.make("ige:DeepSea-v0", sise=8), "sise", "size")
raises(ValueError, lambda: ige.vector.make("ige:DeepSea-v0", size=0), "--size")
raises(ValueError, lambda: ige.vector.make("ige:Nope-v0"), "Nope", "ige:DeepSea-v0")
raises(TypeError, lambda: ige.vector.make("ige:DeepSea-v0", size=[8]), "size")
raises(TypeError, lambda: ige.vector.make("ige:DeepSea-v0", num_envs="4"), "num_envs")
raises(ValueError, lambda: ige.vector.make("ige:DeepSea-v0", num_envs=0), "num_envs")
raises(ValueError, lambda: v.step(np.full(64, 2)), "outside Discrete(2)")
raises(ValueError, lambda: v.step(np.zeros(3, dtype=np.int64)), "shape")
raises(TypeError, lambda: v.step(np.zeros(64, dtype=np.float32)), "integers")
raises(ValueError, lambda: ige.make("Roman-v0", case=9), "--case")
raises(ValueError, raises_later, "render_mode", "rgb_array")

# 8. ige.train: the run library in-process, its summary and progress rows (metrics.csv's names);
# a bad key is a ValueError. (tests/python/test_run.py: no process, Ctrl-C, resume, Policy.)
import tempfile  # noqa: E402

with tempfile.TemporaryDirectory() as tmp:
    rows = []
    s = ige.train(scene="deepsea", size=8, method="rl", env_steps=200000, out=tmp,
                  progress=rows.append)
    check("final_eval_return" in s and s.get("completed") is True and s["out"] == tmp,
          f"ige.train summary: {s}")
    check(rows and rows[-1].get("env_steps", 0) >= 200000 and "eval_success" in rows[-1],
          f"ige.train progress rows: {rows[-1:]}")
    check(os.path.isfile(os.path.join(tmp, "metrics.csv")), "ige.train wrote metrics.csv")
raises(ValueError, lambda: ige.train(scene="deepsea", metod="rl"), "--metod")

# 9. ige.llm: a run's dictionary, read-only (the file is unchanged by reading it).
with tempfile.TemporaryDirectory() as tmp:
    s = ige.train(scene="deepsea", size=6, method="ige", env_steps=20000, out=tmp)
    path = s["dictionary"]
    before = open(path, "rb").read()
    with ige.llm.Dictionary(path) as d:
        states = d.states()
        check(len(d) == s["dictionary_states"] == len(states) and len(states) > 0,
              f"ige.llm: {len(d)} states, summary {s['dictionary_states']}")
        first = states[0]
        check(first["scene"] == "deepsea/paper" and set(first["ratings"]) == {"down", "down-right"} and
              all(0 <= r <= 1 for r in first["ratings"].values()), f"ige.llm state: {first}")
        check(d.ratings(first["state"]) == first["ratings"], "ige.llm ratings(state_text)")
    check(open(path, "rb").read() == before, "ige.llm left the dictionary unchanged")
    junk = os.path.join(tmp, "junk.sqlite")
    open(junk, "w").write("not a database")
    raises(ValueError, lambda: ige.llm.Dictionary(junk), "not a rating dictionary")
    raises(ValueError, lambda: ige.llm.Dictionary(os.path.join(tmp, "none.sqlite")), "no such")

if failures:
    print(f"{len(failures)} failure(s)")
    sys.exit(1)
if gym is None:  # ctest reports exit 77 as skipped (SKIP_RETURN_CODE): a part did not run
    print("ok, but the Gymnasium checks were SKIPPED")
    sys.exit(77)
print("ok")
