"""pyproject.toml: what it declares holds (the build backend can read it, the licence file
exists, every dependency is one celtex uses)."""

import re
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())

#: Import name of each runtime dependency (distribution name -> module).
IMPORTS = {"usd-core": "pxr", "OpenImageIO": "OpenImageIO", "opencolorio": "PyOpenColorIO",
           "numpy": "numpy", "scipy": "scipy", "moderngl": "moderngl"}


def _name(requirement: str) -> str:
    return re.match(r"[A-Za-z0-9_.\-]+", requirement).group(0)


def test_an_spdx_licence_string_needs_setuptools_77_or_newer():
    # PEP 639 licence expressions (license = "Apache-2.0") arrived in setuptools 77.0;
    # setuptools 70 refuses the string.
    assert isinstance(PYPROJECT["project"]["license"], str)
    (setuptools,) = [r for r in PYPROJECT["build-system"]["requires"] if _name(r) == "setuptools"]
    minimum = re.search(r">=\s*(\d+)", setuptools)
    assert minimum and int(minimum.group(1)) >= 77, setuptools


def test_the_licence_file_is_the_declared_licence():
    assert PYPROJECT["project"]["license"] == "Apache-2.0"
    text = (ROOT / "LICENSE").read_text()
    assert "Apache License" in text and "Version 2.0, January 2004" in text
    assert "TERMS AND CONDITIONS FOR USE, REPRODUCTION, AND DISTRIBUTION" in text


def test_every_runtime_dependency_is_imported_by_celtex():
    sources = "\n".join(p.read_text() for folder in ("graph", "nodes", "schemas") for p in (ROOT / folder).glob("*.py"))
    for requirement in PYPROJECT["project"]["dependencies"]:
        name = _name(requirement)
        assert name in IMPORTS, f"{name}: say which module it provides in IMPORTS, or drop it if nothing uses it"
        module = IMPORTS[name]
        assert re.search(rf"^\s*(import|from) {module}\b", sources, re.M), f"nothing imports {module} ({name})"
