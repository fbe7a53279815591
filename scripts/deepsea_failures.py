#!/usr/bin/python3
"""Where a DeepSea IGE run's greedy policy leaves the diagonal, and what its rater said there.

For each run folder (from `ige train` or `ige experiment`, with its checkpoint/ and
dictionary.sqlite) this plays the greedy policy once (`ige rollout --policy checkpoint --greedy`),
reads every rating of the run's dictionary (`ige llm dump --json`) and prints one JSON line:
the row where the greedy path leaves the diagonal (null: it reaches the goal), the ratings of
"left"/"right" ("down"/"down-right" in the paper variant) in that cell, the diagonal cells the
dictionary holds (how far down the run ever got on the diagonal), the diagonal cells whose rating
puts the wrong move first (the error model's mistakes on the path), and the rating points the
greedy path collects against those of the diagonal as far as the dictionary holds it.

Usage: deepsea_failures.py --ige build/ige --variant bsuite --size 128 RUN [RUN ...]
"""
import argparse
import json
import re
import subprocess
import sys

POS = re.compile(r"Agent position: x=(\d+), y=(\d+)\.")


def ratings(ige, run):
    out = subprocess.run([ige, "llm", "dump", "--dictionary", f"{run}/dictionary.sqlite", "--json"],
                         capture_output=True, text=True, check=True).stdout
    cells = {}
    for line in out.splitlines():
        e = json.loads(line)
        m = POS.search(e["state"])
        if not m:
            continue
        col, row = int(m.group(1)), int(m.group(2))
        cells.setdefault((row, col), {})[e["action"]] = e["rating"]
    return cells


def greedy_path(ige, run, variant, size):
    out = subprocess.run([ige, "rollout", "--scene", "deepsea", "--variant", variant, "--size",
                          str(size), "--policy", "checkpoint", "--checkpoint", run, "--greedy",
                          "--json"], capture_output=True, text=True, check=True).stdout
    path = [(0, 0)]
    for line in out.splitlines():
        s = json.loads(line)
        if s.get("episode", 0) != 0:
            break
        if "row" in s:
            path.append((s["row"], s["col"]))
        if s.get("terminated") or s.get("truncated"):
            break
    return path


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--ige", required=True)
    ap.add_argument("--variant", default="bsuite", choices=["bsuite", "paper"])
    ap.add_argument("--size", type=int, required=True)
    ap.add_argument("runs", nargs="+")
    a = ap.parse_args()
    good, bad = ("right", "left") if a.variant == "bsuite" else ("down-right", "down")
    for run in a.runs:
        cells = ratings(a.ige, run)
        path = greedy_path(a.ige, run, a.variant, a.size)
        leave = next((r for (r, c) in path[1:] if c != r and r < a.size), None)
        leave_row = None if leave is None else leave - 1  # the diagonal cell it left from
        diag = [i for i in range(a.size) if (i, i) in cells]
        wrong = [i for i in diag if cells[(i, i)].get(bad, 0) > cells[(i, i)].get(good, 0)]

        def points(cell_list, moves):
            return sum(cells.get(cell, {}).get(m, 0.0) for cell, m in zip(cell_list, moves))

        # The move each step of the greedy path made: right if its column grew.
        moves = [good if c1 > c0 else bad for (r0, c0), (r1, c1) in zip(path, path[1:])]
        reach = max(diag) + 1 if diag else 0
        row = {
            "run": run,
            "leaves_diagonal_at_row": leave_row,
            "rating_there": cells.get((leave_row, leave_row)) if leave_row is not None else None,
            "diagonal_cells_in_dictionary": len(diag),
            "diagonal_reached_to_row": reach - 1,
            "diagonal_rows_rating_the_wrong_move_best": wrong,
            "states_in_dictionary": len(cells),
            "greedy_path_rating_points": round(points(path[:-1], moves), 3),
            "diagonal_rating_points_to_that_row": round(
                sum(cells[(i, i)].get(good, 0.0) for i in range(reach) if (i, i) in cells), 3),
        }
        print(json.dumps(row))
    return 0


if __name__ == "__main__":
    sys.exit(main())
