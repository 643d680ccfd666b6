"""The real-data guard of conftest: a missing dataset skips locally and FAILS when CI is set."""

from __future__ import annotations

import pytest

from conftest import SHARED_DATA, data_dir, require_data


def test_missing_dataset_skips_without_ci(monkeypatch):
    monkeypatch.delenv("CI", raising=False)
    with pytest.raises(pytest.skip.Exception, match="not found"):
        data_dir("no_such_dataset")
    with pytest.raises(pytest.skip.Exception, match="not found"):
        require_data(SHARED_DATA / "no_such_file", "a file")


def test_missing_dataset_fails_when_ci_is_set(monkeypatch):
    monkeypatch.setenv("CI", "true")
    with pytest.raises(pytest.fail.Exception, match="CI is set"):
        data_dir("no_such_dataset")
    with pytest.raises(pytest.fail.Exception, match="CI is set"):
        require_data(SHARED_DATA / "no_such_file", "a file")
