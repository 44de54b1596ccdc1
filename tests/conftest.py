"""Fixtures of the whole suite."""

from __future__ import annotations

import os

import pytest


@pytest.fixture(scope="session", autouse=True)
def _generated_models_in_a_temporary_cache(tmp_path_factory):
    """Generated robot models (``trocar.symbolic.cache``: the compiled loop's dynamics, the
    identification's regressor) go to a folder of this session, not to the user's
    ``~/.cache/trocar``; a ``TROCAR_CACHE`` already set is kept."""
    if os.environ.get("TROCAR_CACHE"):
        yield
        return
    os.environ["TROCAR_CACHE"] = str(tmp_path_factory.mktemp("trocar-cache"))
    try:
        yield
    finally:
        os.environ.pop("TROCAR_CACHE", None)
