"""Keeping freed memory: applies on glibc, and arrays freed and made again reuse it."""

from __future__ import annotations

import resource
import sys

import numpy as np
import pytest

from tlgc import _memory


def _three_arrays_of_2_mb() -> float:
    # Freed together they leave more free memory atop the heap than glibc's
    # default trims at, so each call would fault ~1500 pages in again.
    arrays = [np.ones(1 << 18) for _ in range(3)]
    return float(sum(a.sum() for a in arrays))


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc only")
def test_freed_megabytes_come_back_without_page_faults() -> None:
    assert _memory.keep_freed_memory()
    _three_arrays_of_2_mb()
    before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
    for _ in range(10):
        _three_arrays_of_2_mb()
    assert resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before < 100


def test_it_refuses_quietly_off_linux(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(_memory.sys, "platform", "darwin")
    assert _memory.keep_freed_memory() is False
