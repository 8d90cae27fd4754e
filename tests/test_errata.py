"""The errata verdicts: a change in derivation or numerics that alters one must fail here."""

import pytest

from flapping_formations.errata import all_checks

EXPECTED_DIFFERS = {"R", "X1-inverse", "table-Re_f", "table-speed-range"}


@pytest.fixture(scope="module")
def checks():
    return {c.key: c for c in all_checks(["parameters", "solo"])}


def test_keys_unique():
    keys = [c.key for c in all_checks(["parameters", "solo"])]
    assert len(keys) == len(set(keys))


def test_discrepancies_found(checks):
    differs = {k for k, c in checks.items() if c.verdict == "differs"}
    assert differs == EXPECTED_DIFFERS


def test_every_discrepancy_has_correction_and_evidence(checks):
    for c in checks.values():
        if c.verdict == "differs":
            assert c.corrected and c.evidence


def test_R_numerics_side_with_derivation(checks):
    n = checks["R"].numbers
    assert abs(n["R_num"] - n["R_derived"]) < 1e-3 * n["R_derived"]
    assert abs(n["R_num"] - n["R_printed"]) > 0.5 * n["R_derived"]


def test_inverse_numerics_side_with_derivation(checks):
    n = checks["X1-inverse"].numbers
    assert n["err_derived"] < 0.1 * n["err_printed"]
