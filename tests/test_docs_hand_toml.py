"""docs/hand-toml.md lists every key the hand loader reads, and every key the shipped hands use."""

from __future__ import annotations

import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib


def _documented() -> set[str]:
    text = (ROOT / "docs" / "hand-toml.md").read_text()
    return set(re.findall(r"^\| `(\w+)` \|", text, flags=re.M))


def test_every_key_of_the_shipped_hands_is_documented():
    keys = set()
    for path in (ROOT / "robots").glob("*.toml"):
        doc = tomllib.loads(path.read_text())
        keys |= {k for k in doc if k not in ("tolerances", "fingers")}
        keys |= set(doc.get("tolerances", {}))
        for f in doc.get("fingers", []):
            keys |= set(f)
    assert keys and keys <= _documented(), keys - _documented()


def test_every_key_the_loader_reads_is_documented():
    src = (ROOT / "reach_icr" / "hand" / "description.py").read_text()  # the TOML loader
    read = set(re.findall(r"_get\(\w+, \"(\w+)\"", src)) | set(re.findall(r"\b(?:doc|fd|tol)\.get\(\"(\w+)\"", src))
    read -= {"tolerances", "fingers"}
    assert read and read <= _documented(), read - _documented()
