"""The mutation check's list stays applicable: every deliberate fault of ``tools/mutation_check.py`` names a
snippet that occurs exactly once in its file, and names test files that exist (the check itself runs outside the
default suite: ``python tools/mutation_check.py``)."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("mutation_check", ROOT / "tools" / "mutation_check.py")
mc = importlib.util.module_from_spec(_spec)
sys.modules["mutation_check"] = mc  # dataclasses look their module up there
_spec.loader.exec_module(mc)


@pytest.mark.parametrize("m", mc.MUTATIONS, ids=[m.name for m in mc.MUTATIONS])
def test_each_mutation_applies_and_names_its_tests(m):
    assert mc.check_applicable(m) is None, mc.check_applicable(m)
    assert m.old != m.new and m.tests
    for t in m.tests:
        assert (ROOT / t).is_file(), t


def test_a_stale_snippet_is_reported(tmp_path):
    m = mc.Mutation("x", "a.py", "not there", "y", ("tests/test_layout.py",), "why")
    (tmp_path / "a.py").write_text("something else\n")
    assert "occurs 0 times" in mc.check_applicable(m, tmp_path)
