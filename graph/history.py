"""What each (shot, node, frame) last evaluated to, so ``--explain`` can say what changed."""

from __future__ import annotations

import json
import sqlite3
from pathlib import Path


#: The frame column of a per-shot node's row.
SHOT = "shot"


class History:
    def __init__(self, db_path: Path) -> None:
        self.db_path = db_path

    def _connect(self) -> sqlite3.Connection:
        con = sqlite3.connect(self.db_path, timeout=30)
        con.execute("CREATE TABLE IF NOT EXISTS evals (shot TEXT, node TEXT, frame INTEGER, key TEXT, "
                    "ingredients TEXT, PRIMARY KEY (shot, node, frame))")
        return con

    def get(self, shot: str, node: str, frame: int | None) -> dict | None:
        """The ingredients ``node`` last had at ``frame`` (None: a per-shot node's)."""
        with self._connect() as con:
            row = con.execute("SELECT ingredients FROM evals WHERE shot=? AND node=? AND frame=?",
                              (shot, node, SHOT if frame is None else frame)).fetchone()
        return json.loads(row[0]) if row else None

    def record(self, shot: str, plan) -> None:
        keys = [*plan.keys.items(), *plan.read.items(), (SHOT, plan.shot_keys)]
        rows = [(shot, node, frame, key, json.dumps(plan.tasks[key].ingredients, sort_keys=True))
                for frame, by_node in keys for node, key in by_node.items()]
        try:
            with self._connect() as con:
                con.executemany("INSERT OR REPLACE INTO evals VALUES (?, ?, ?, ?, ?)", rows)
        except sqlite3.Error:
            pass  # history only serves --explain; a locked database must not fail a render


def explain_change(before: dict | None, after: dict) -> str:
    """Why a node recomputed: the ingredients that differ from its last evaluation.

    ``before`` comes back from the JSON history, so ``after`` is compared as JSON too: a
    tuple default and the list it was stored as are one value."""
    after = json.loads(json.dumps(after, sort_keys=True))
    if before is None:
        return "first evaluation of this node and frame"
    if before == after:
        return "its cache entry was missing or damaged"
    reasons = []
    if before.get("version") != after["version"]:
        reasons.append(f"type version {before.get('version')} -> {after['version']}")
    for name in sorted(set(before.get("params", {})) | set(after["params"])):
        old, new = before.get("params", {}).get(name), after["params"].get(name)
        if old != new:
            kind = "file" if isinstance(new, dict) and "file" in new else "prim" if isinstance(new, dict) and "prim" in new else "value"
            reasons.append(f"inputs:{name} {kind} changed" if kind != "value" else f"inputs:{name} {old!r} -> {new!r}")
    for name in sorted(set(before.get("inputs", {})) | set(after["inputs"])):
        if before.get("inputs", {}).get(name) != after["inputs"].get(name):
            reasons.append(f"upstream of inputs:{name} changed")
    for name in sorted(set(before.get("environment", {})) | set(after.get("environment", {}))):
        if before.get("environment", {}).get(name) != after.get("environment", {}).get(name):
            reasons.append(f"{name} changed")
    if before.get("frame") != after.get("frame"):
        reasons.append("frame")
    if before.get("frames") != after.get("frames"):
        reasons.append(f"frames: {len(before.get('frames') or [])} -> {len(after.get('frames') or [])}")
    return ", ".join(reasons) or "ingredients changed"
