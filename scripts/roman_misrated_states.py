#!/usr/bin/python3
"""Which states of a ROMAN rating dictionary rate a wrong skill best.

For every state in the dictionary, the skill due is the first sub-task of the chain whose OI
state is false in the state's text (Button once all are set: the hand still has to go home),
the oracle's choice; a state is misrated when another skill's rating is above the due one's.
Prints, per skill due, misrated / rated states, then a few misrated states with their ratings.

Usage: roman_misrated_states.py DICTIONARY.sqlite [EXAMPLES]
"""
import collections
import re
import sqlite3
import sys

CHAIN = [("drawer_open", "Pull"), ("cover_removed", "PickDrop"), ("door_open", "RotateOpen"),
         ("rack_placed", "PickPlace"), ("vial_in_rack", "PickInsert"),
         ("rack_on_conveyor", "Push"), ("button_pressed", "Button")]


def due(state):
    for bit, skill in CHAIN:
        if re.search(bit + "=false", state):
            return skill
    return "Button"


def main(path, examples):
    db = sqlite3.connect("file:%s?mode=ro" % path, uri=True)
    ratings, text = collections.defaultdict(dict), {}
    for key, state, action, rating in db.execute(
            "SELECT state_key, state, action, rating FROM ratings WHERE scene LIKE 'roman/%'"):
        ratings[key][action] = rating
        text[key] = state
    wrong, total, shown = collections.Counter(), collections.Counter(), 0
    for key, r in ratings.items():
        want = due(text[key])
        total[want] += 1
        if max(r.values()) > r.get(want, 0):
            wrong[want] += 1
            if shown < examples:
                shown += 1
                print("due %s: %s | %s" % (want, {a: round(v, 2) for a, v in r.items()},
                                           text[key].split(". Hand")[0]))
    print("misrated / rated, by the skill due:",
          {s: "%d/%d" % (wrong[s], total[s]) for s in total},
          "total %d/%d" % (sum(wrong.values()), sum(total.values())))


if __name__ == "__main__":
    if len(sys.argv) < 2:
        sys.exit(__doc__)
    main(sys.argv[1], int(sys.argv[2]) if len(sys.argv) > 2 else 3)
