"""Shared test fixtures: where the shared reference files live."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


def shared_dir() -> Path:
    """The project's shared/ folder: $SOFTARM_SHARED, else ../shared beside the checkout."""
    env = os.environ.get("SOFTARM_SHARED")
    return Path(env) if env else REPO.parent / "shared"


@pytest.fixture(scope="session")
def shared() -> Path:
    d = shared_dir()
    if not (d / "reference" / "seed_values.json").exists():
        pytest.skip(f"shared/ not found at {d}")
    return d


@pytest.fixture(scope="module")
def single_thread_blas():
    """Small dense factorizations run far faster single-threaded on a shared 2-core machine."""
    from softarm.synthesis._blas import blas_threads, limit_blas_threads

    before = blas_threads()
    limit_blas_threads(1)
    yield
    if before:
        limit_blas_threads(before)
