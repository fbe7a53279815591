"""ige.llm: an LLM rating dictionary (the SQLite file `ige train --dictionary` writes), opened
read-only: nothing here writes to it, so it can be read while a run is adding to it."""
import os
import sqlite3

SCHEMA_VERSION = 1  # systems/llm/dictionary.hpp kSchemaVersion


class Dictionary:
    """`Dictionary(path)`: the states and ratings of a dictionary file. A missing file, a file
    that is not a rating dictionary or one of a newer schema raises ValueError (the file is
    left untouched)."""

    def __init__(self, path):
        self.path = os.fspath(path)
        if not os.path.isfile(self.path):
            raise ValueError(f"{self.path}: no such dictionary file")
        try:
            self._db = sqlite3.connect(f"file:{self.path}?mode=ro", uri=True)
            tables = {r[0] for r in self._db.execute(
                "SELECT name FROM sqlite_master WHERE type='table'")}
            version = self._db.execute("PRAGMA user_version").fetchone()[0]
        except sqlite3.DatabaseError as e:
            raise ValueError(f"{self.path}: not a rating dictionary ({e})") from None
        if "ratings" not in tables:
            self._db.close()
            raise ValueError(f"{self.path}: not a rating dictionary (no ratings table)")
        if version > SCHEMA_VERSION:
            self._db.close()
            raise ValueError(f"{self.path}: written by a newer ige (schema {version}, this module "
                             f"reads up to {SCHEMA_VERSION})")

    def __len__(self):
        """The number of rated states (over every scene, context and prompt version)."""
        return self._db.execute("SELECT count(*) FROM (SELECT DISTINCT scene, context, "
                                "prompt_version, state_key FROM ratings)").fetchone()[0]

    def states(self, scene=None):
        """Every rated state: [{"scene", "state", "state_key", "backend", "model",
        "ratings": {action: rating}}], in the order they were first rated."""
        q = ("SELECT scene, context, prompt_version, state_key, state, action, rating, backend, "
             "model FROM ratings" + (" WHERE scene = ?" if scene else "") + " ORDER BY rowid")
        out, index = [], {}
        for sc, ctx, pv, key, state, action, rating, backend, model in self._db.execute(
                q, (scene,) if scene else ()):
            k = (sc, ctx, pv, key)
            if k not in index:
                index[k] = len(out)
                out.append({"scene": sc, "state": state, "state_key": key & (2**64 - 1),
                            "backend": backend, "model": model, "ratings": {}})
            out[index[k]]["ratings"][action] = rating
        return out

    def ratings(self, state_text, scene=None):
        """{action: rating} of the state whose text is `state_text` (empty when not rated)."""
        for s in self.states(scene):
            if s["state"] == state_text:
                return dict(s["ratings"])
        return {}

    def close(self):
        self._db.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def open_dictionary(path):
    """The dictionary at `path`, read-only."""
    return Dictionary(path)
