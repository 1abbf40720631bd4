"""Test-wide settings.

The suite builds hundreds of model variants; compiling each to C would cost far more
than it saves, so tests run CasADi's virtual machine unless a test switches the
compiled path on itself (the ``compiling`` fixture, with its own cache directory, or
``shared_cache``, one for the session).
"""

import os

import pytest

os.environ.setdefault("TETHER_OCP_COMPILE", "0")


@pytest.fixture(scope="session")
def shared_cache(tmp_path_factory):
    """A compiled-code cache, empty at the start of the session, for the tests that share
    what they compile (the elastic line's tests and the notebook that runs it)."""
    return tmp_path_factory.mktemp("shared_cache")


@pytest.fixture
def compiling(tmp_path, monkeypatch):
    """The compiled path, as a user runs it, with an empty cache of its own (its path)."""
    from tether_ocp.integrators import compiled

    monkeypatch.setenv("TETHER_OCP_COMPILE", "1")
    monkeypatch.setenv("TETHER_OCP_CACHE", str(tmp_path))
    monkeypatch.delenv("TETHER_OCP_CC", raising=False)
    if compiled.compiler() is None:
        pytest.skip("no C compiler on this machine")
    return tmp_path
