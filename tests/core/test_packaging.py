"""pyproject.toml: the license is an SPDX expression (PEP 639), not the deprecated table that made
setuptools print its deprecation banner on every `make`; the build needs a setuptools that reads it."""

from __future__ import annotations

import re
import sys
from pathlib import Path

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

PYPROJECT = Path(__file__).resolve().parents[2] / "pyproject.toml"


def test_license_is_an_spdx_string():
    data = tomllib.loads(PYPROJECT.read_text(encoding="utf-8"))
    license = data["project"]["license"]
    assert isinstance(license, str), "a table ({text = ...}) is deprecated by setuptools: use an SPDX string"
    assert re.fullmatch(r"[A-Za-z0-9.\-+]+( (AND|OR|WITH) [A-Za-z0-9.\-+]+)*", license), license
    assert not any(c.startswith("License ::") for c in data["project"].get("classifiers", [])), \
        "a License classifier next to an SPDX license is an error for setuptools >= 77"
    requires = " ".join(data["build-system"]["requires"])
    m = re.search(r"setuptools>=(\d+)", requires)
    assert m and int(m.group(1)) >= 77, "PEP 639 license strings need setuptools >= 77"


def test_the_project_depends_on_what_the_server_imports():
    deps = " ".join(tomllib.loads(PYPROJECT.read_text(encoding="utf-8"))["project"]["dependencies"])
    for name in ("jedi", "pyflakes", "tomli"):
        assert name in deps, name
