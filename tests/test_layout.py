"""docs/layout.md lists every module of the package, one line each, and no module that is gone."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "reach_icr"


def _modules() -> set[str]:
    out = set()
    for p in PACKAGE.rglob("*.py"):
        if p.name == "__main__.py" or (p.name == "__init__.py" and len(p.read_text().strip()) < 60):
            continue  # the entry point and empty (or one-import) package markers
        out.add(p.relative_to(PACKAGE).as_posix())
    return out


def test_layout_lists_every_module_once():
    listed = re.findall(r"^- `([^`]+\.py)`: \S", (ROOT / "docs" / "layout.md").read_text(), flags=re.M)
    assert len(listed) == len(set(listed)), "a module is listed twice"
    modules = _modules()
    assert not modules - set(listed), f"not in docs/layout.md: {sorted(modules - set(listed))}"
    assert not set(listed) - modules, f"in docs/layout.md but not in reach_icr/: {sorted(set(listed) - modules)}"


def test_the_wheel_lists_every_subpackage():
    """pyproject.toml names its packages one by one: a new subpackage left out would be missing from the wheel."""
    try:
        import tomllib
    except ModuleNotFoundError:  # Python 3.10
        import tomli as tomllib
    listed = set(tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"])
    packages = {".".join(p.parent.relative_to(ROOT).parts) for p in PACKAGE.rglob("__init__.py")}
    assert not packages - listed, f"add to [tool.setuptools] packages: {sorted(packages - listed)}"
