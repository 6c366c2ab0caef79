"""The test tiers of tests/conftest.py: every test module is in exactly one, and a test carries
exactly one tier marker."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.conftest import INTEGRATION, SIL, SIL_TESTS, TIERS, UNIT

HERE = Path(__file__).resolve().parent


def test_every_test_module_has_exactly_one_tier_and_the_table_names_no_missing_file():
    modules = {p.stem for p in HERE.glob("test_*.py")}
    assert modules - TIERS.keys() == set(), "modules without a tier"
    assert TIERS.keys() - modules == set(), "tiers of modules that do not exist"
    assert set(TIERS.values()) == {UNIT, INTEGRATION, SIL}


def test_every_test_promoted_to_the_sil_tier_exists_in_its_module():
    for module, names in SIL_TESTS.items():
        text = (HERE / f"{module}.py").read_text(encoding="utf-8")
        assert TIERS[module] != SIL, module
        for name in names:
            assert f"def {name}(" in text, f"{module}::{name}"


def test_this_test_carries_exactly_its_modules_tier(request):
    tiers = [m.name for m in request.node.iter_markers() if m.name in (UNIT, INTEGRATION, SIL)]
    assert tiers == [TIERS["test_tiers"]]


@pytest.mark.sil
def test_an_explicit_sil_mark_puts_a_test_in_the_sil_tier_only(request):
    tiers = [m.name for m in request.node.iter_markers() if m.name in (UNIT, INTEGRATION, SIL)]
    assert tiers == [SIL]
