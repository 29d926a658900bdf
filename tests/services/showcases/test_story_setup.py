"""The story starts from a fresh learner's store, and never from one in use."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from services.learner import store_file
from services.showcases.story_setup import StoryFailed, fresh_store


def test_an_earlier_storys_store_is_deleted_with_its_journal(tmp_path: Path) -> None:
    store = tmp_path / "skills.sqlite3"
    left = [store, tmp_path / "skills.sqlite3-wal", tmp_path / "skills.sqlite3-shm"]
    for path in left:
        path.write_bytes(b"from an earlier run")
    kept = tmp_path / "session.mcap"
    kept.write_bytes(b"not the store's")
    fresh_store(store)
    assert not any(path.exists() for path in left)
    assert kept.read_bytes() == b"not the store's"
    fresh_store(store)  # nothing there: nothing to do


def test_a_store_in_use_is_refused_and_left_as_it_is(tmp_path: Path) -> None:
    store = tmp_path / "skills.sqlite3"
    store.write_bytes(b"a running learner's")
    lock = store_file.acquire_lock(store)  # as the running learner holds it
    try:
        with pytest.raises(StoryFailed) as info:
            fresh_store(store)
    finally:
        os.close(lock)
    assert f"(pid {os.getpid()})" in str(info.value)
    assert f"is another story running in {tmp_path}?" in str(info.value)
    assert store.read_bytes() == b"a running learner's"
