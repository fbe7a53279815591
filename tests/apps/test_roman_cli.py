"""`ige rollout --scene roman` and `ige eval --scene roman`: the task order seen from outside,
the JSON fields, and the bad-input errors (one line on stderr, exit code 2).
Usage: test_roman_cli.py PATH_TO_IGE
"""
import json
import subprocess
import sys

IGE = sys.argv[1]
OI = ["drawer_open", "cover_removed", "door_open", "rack_placed", "vial_in_rack",
      "rack_on_conveyor", "button_pressed"]
failures = []


def check(cond, msg):
    if not cond:
        failures.append(msg)
        print("FAIL:", msg)


def rows(args):
    p = subprocess.run([IGE] + args, capture_output=True, text=True, timeout=300)
    check(p.returncode == 0, f"{args}: exit {p.returncode}: {p.stderr.strip()}")
    return [json.loads(line) for line in p.stdout.splitlines() if line.strip()]


# PickInsert first, with the drawer shut: the vial is neither racked nor visible.
r = rows(["rollout", "--scene", "roman", "--case", "7", "--actions", "4", "--json"])
check(len(r) == 1, "one row per decision")
row = r[0]
for key in ["t", "reward", "terminated", "truncated", "skill", "oi", "visible"]:
    check(key in row, f"rollout row has {key}")
check(row["skill"] == "PickInsert", "skill by name")
check(sorted(row["oi"].keys()) == sorted(OI), "the seven OI states by name")
check(not row["oi"]["vial_in_rack"], "vial not racked out of order")
check("vial" not in row["visible"], "vial not visible in the shut drawer")
check(not any(row["oi"].values()), "nothing done")

# Ten decisions of Pull, then ten of PickDrop: drawer open, cover off, the vial in view.
r = rows(["rollout", "--scene", "roman", "--case", "7", "--actions",
          ",".join(["0"] * 10 + ["1"] * 10), "--json"])
check(len(r) == 20, "twenty rows")
check(r[9]["oi"]["drawer_open"], "Pull opened the drawer within 10 s")
check("vial" not in r[9]["visible"], "vial still under the cover after Pull")
last = r[-1]
check(last["oi"]["drawer_open"] and last["oi"]["cover_removed"], "drawer open, cover removed")
check("vial" in last["visible"] and "box_cover" in last["visible"], "vial and cover visible")
check(all(x["reward"] == 0 for x in r), "no reward before the whole sequence")

# The gating observation as the policy sees it: with --noise-cm 2 its 18 object-position values
# differ from the --noise-cm 0 ones by about sigma; nothing else in the row changes.
acts = ",".join(["6"] * 4)
quiet = rows(["rollout", "--scene", "roman", "--case", "2", "--actions", acts, "--json"])
noisy = rows(["rollout", "--scene", "roman", "--case", "2", "--noise-cm", "2", "--actions", acts,
              "--json"])
check(len(quiet) == 4 and len(noisy) == 4 and all(len(x["obs"]) == 41 for x in quiet + noisy),
      "rollout rows carry the 41-value obs")
if len(quiet) == 4 and len(noisy) == 4:
    d = [b - a for q, n in zip(quiet, noisy) for a, b in zip(q["obs"][8:26], n["obs"][8:26])]
    rms = (sum(x * x for x in d) / len(d)) ** 0.5
    check(0.012 < rms < 0.03, f"position values differ by about 2 cm (rms {rms:.4f} m)")
    same = all(q["obs"][:8] + q["obs"][26:] == n["obs"][:8] + n["obs"][26:]
               for q, n in zip(quiet, noisy))
    check(same, "hand, forces, flags, OI states and visibility are the same")
    check(all(q["oi"] == n["oi"] for q, n in zip(quiet, noisy)), "the skills did the same")

# Case 1 (only the button left): the oracle succeeds; eval reports its fields.
e = rows(["eval", "--scene", "roman", "--policy", "oracle", "--case", "1", "--episodes", "2",
          "--json"])
check(len(e) == 1, "one eval row")
if e:
    for key in ["success_rate", "mean_return", "mean_decisions", "episodes"]:
        check(key in e[0], f"eval row has {key}")
    check(e[0]["success_rate"] == 1.0 and e[0]["episodes"] == 2, "oracle solves case 1")
    check(e[0].get("epsilon") == 0, "eval row has the oracle's epsilon")

# --epsilon: a share of the oracle's decisions take a random skill instead, from the policy's
# stream: the same seed gives the same episode, epsilon 1 plays no oracle skill at all.
def skills(args):
    return [x["skill"] for x in rows(["rollout", "--scene", "roman", "--case", "2", "--arm",
                                      "kinematic", "--policy", "oracle", "--json"] + args)]
a, b = skills(["--epsilon", "0.5", "--seed", "4"]), skills(["--epsilon", "0.5", "--seed", "4"])
check(a == b and len(a) > 0, "--epsilon: same seed, same choices")
check(any(x not in ("Push", "Button") for x in a), f"--epsilon 0.5 strays off case 2's skills: {a}")
check(all(x in ("Push", "Button") for x in skills([])), "no --epsilon: the oracle's skills only")

# Bad input: one line on stderr naming the flag, exit 2, nothing on stdout.
for args, flag in [
    (["rollout", "--scene", "roman", "--case", "8", "--actions", "0"], "--case"),
    (["rollout", "--scene", "roman", "--case", "0", "--actions", "0"], "--case"),
    (["rollout", "--scene", "roman", "--noise-cm", "-1", "--actions", "0"], "--noise-cm"),
    (["rollout", "--scene", "roman", "--skill-noise-cm", "3", "--actions", "0"],
     "--skill-noise-cm"),
    (["rollout", "--scene", "roman", "--arm", "soft", "--actions", "0"], "--arm"),
    (["rollout", "--scene", "roman", "--actions", "7"], "--actions"),
    (["rollout", "--scene", "roman", "--urdf", "/nonexistent/panda.urdf", "--actions", "0"],
     "--urdf"),
    (["eval", "--scene", "roman", "--policy", "greedy"], "--policy"),
    (["eval", "--scene", "roman", "--case", "12"], "--case"),
    (["eval", "--scene", "roman", "--epsilon", "1.5"], "--epsilon"),
    (["eval", "--scene", "roman", "--policy", "random", "--epsilon", "0.1"], "--epsilon"),
    (["rollout", "--scene", "roman", "--epsilon", "0.1", "--actions", "0"], "--epsilon"),
]:
    p = subprocess.run([IGE] + args, capture_output=True, text=True, timeout=60)
    check(p.returncode == 2, f"{args}: exit 2, got {p.returncode}")
    check(flag in p.stderr and len(p.stderr.strip().splitlines()) == 1,
          f"{args}: one line naming {flag}: {p.stderr!r}")
    check(p.stdout == "", f"{args}: nothing on stdout")

if failures:
    print(f"{len(failures)} failure(s)")
    sys.exit(1)
print("ok")
