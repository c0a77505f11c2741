"""core._result_cache: the race line's offsets survive the process, and a bad entry never fails."""

from __future__ import annotations

import numpy as np
import pytest
from test_track_reference import stadium

from nearlimits.core import _result_cache, berline
from nearlimits.core.planners import viability


def _solver(value):
    calls = []

    def make():
        calls.append(1)
        return value

    return make, calls


def test_an_entry_is_computed_once_and_read_back_bitwise(tmp_path, monkeypatch):
    monkeypatch.setenv("NEARLIMITS_CACHE_DIR", str(tmp_path))
    value = np.random.default_rng(0).normal(size=500)
    make, calls = _solver(value)
    first = _result_cache.cached_array("t", b"key", np, make)
    second = _result_cache.cached_array("t", b"key", np, make)
    assert calls == [1] and np.array_equal(first, value) and np.array_equal(second, value)
    other = _result_cache.cached_array("t", b"other key", np, make)
    assert calls == [1, 1] and np.array_equal(other, value)  # another key is another entry


def test_a_corrupt_entry_is_recomputed_and_rewritten(tmp_path, monkeypatch):
    monkeypatch.setenv("NEARLIMITS_CACHE_DIR", str(tmp_path))
    make, calls = _solver(np.arange(10.0))
    path = _result_cache.entry_path("t", b"key", np)
    path.parent.mkdir(parents=True)
    path.write_bytes(b"not an array")
    assert np.array_equal(_result_cache.cached_array("t", b"key", np, make), np.arange(10.0))
    assert calls == [1] and np.array_equal(np.load(path), np.arange(10.0))


def test_an_unwritable_folder_still_returns_the_result(tmp_path, monkeypatch):
    blocker = tmp_path / "a file"
    blocker.write_text("the cache root cannot be a folder here")
    monkeypatch.setenv("NEARLIMITS_CACHE_DIR", str(blocker))
    make, calls = _solver(np.ones(3))
    assert np.array_equal(_result_cache.cached_array("t", b"key", np, make), np.ones(3))
    assert np.array_equal(_result_cache.cached_array("t", b"key", np, make), np.ones(3))
    assert calls == [1, 1] and list(tmp_path.iterdir()) == [blocker]


def test_the_race_line_offsets_come_from_disk_in_a_new_process(tmp_path, monkeypatch):
    monkeypatch.setenv("NEARLIMITS_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(viability, "_RACELINES", {})
    track = stadium(radius_m=30.0, straight_m=120.0, width_m=6.0)
    solved = viability.min_curvature_n(track, berline())
    assert np.abs(solved).max() > 2.0  # the line uses the track's width
    # what a second process sees: nothing in memory, and a QP that must not run
    monkeypatch.setattr(viability, "_RACELINES", {})
    monkeypatch.setattr(viability, "min_curvature_offsets", lambda *a, **k: pytest.fail("the QP ran again"))
    assert np.array_equal(viability.min_curvature_n(track, berline()), solved)
    with pytest.raises(pytest.fail.Exception, match="the QP ran again"):  # another circuit is another entry
        viability.min_curvature_n(stadium(radius_m=31.0, straight_m=120.0, width_m=6.0), berline())
