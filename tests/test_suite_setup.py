"""The test suite's own setup (tests/conftest.py): the heavy fixtures it groups still exist, and
the tests that share them land in one xdist group."""

from __future__ import annotations

import importlib.util
import re
from pathlib import Path
from types import ModuleType

import pytest

TESTS = Path(__file__).resolve().parent


def _conftest() -> ModuleType:
    spec = importlib.util.spec_from_file_location("_suite_conftest", TESTS / "conftest.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_every_heavy_fixture_is_defined_where_its_key_says() -> None:
    """A renamed or moved fixture would silently lose its group (and be built once per worker)."""
    heavy = _conftest().HEAVY_FIXTURES
    assert heavy
    for key in heavy:
        where, name = key.split("::")
        path = TESTS.parent / where
        source = path if path.suffix == ".py" else path / "conftest.py"
        assert source.is_file(), key
        text = source.read_text()
        assert re.search(rf"@pytest\.fixture\(scope=\"(session|module)\"\)\ndef {name}\(", text), key


def test_tests_sharing_a_heavy_fixture_share_an_xdist_group(request: pytest.FixtureRequest) -> None:
    """Every collected test that uses a heavy fixture carries a group, the same one for all the
    tests of that fixture (so under xdist it is built on one worker)."""
    heavy = _conftest().HEAVY_FIXTURES
    groups: dict[str, set[str]] = {}
    for item in request.session.items:
        info = getattr(item, "_fixtureinfo", None)
        for name in item.fixturenames if info is not None else ():
            for fixturedef in info.name2fixturedefs.get(name, ()):
                key = f"{fixturedef.baseid}::{name}"
                if key in heavy:
                    mark = item.get_closest_marker("xdist_group")
                    assert mark is not None, item.nodeid
                    groups.setdefault(key, set()).add(mark.args[0] if mark.args else mark.kwargs["name"])
    assert all(len(names) == 1 for names in groups.values()), groups
