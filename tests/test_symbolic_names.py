"""symbolic.derived(name) asks a submodule that lists its names (NAMES) directly: a chain or feedback
formula must not derive the solo, stability and drag modules ahead of it (minutes on a cold cache)."""

import pytest

from flapping_formations import symbolic
from flapping_formations.symbolic import chains, drag, feedback, fleets, separation, solo, stability


def test_each_listing_is_what_its_module_derives():
    for m in (chains, feedback):
        assert set(m.derived()) == m.NAMES


def test_a_listed_name_is_found_without_the_modules_ahead(monkeypatch):
    def refuse():
        raise AssertionError("a module ahead was derived")
    for m in (fleets, solo, separation, stability, drag):
        monkeypatch.setattr(m, "derived", refuse)
    for name in ("chain_H", "chain_stiffness", "feedback_dlambda_db0"):
        assert symbolic.derived(name).name == name
    with pytest.raises(AssertionError, match="a module ahead was derived"):
        symbolic.derived("stability_S")                     # unlisted: the ordered scan, as before
