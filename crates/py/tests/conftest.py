"""Shared fixtures: a synthetic subject and its task; SIGINT as Python's default."""

import signal

import pytest

import handsynth as hs


@pytest.fixture(scope="session")
def synthetic():
    """(truth model, angles (m, r), task with truth): a random generic subject (lengths ±15 %,
    axes tilted up to 5° and moved up to 2 mm) seen in 30 frames, exact poses."""
    truth = hs.random_subject(hs.nominal_hand(), seed=11)
    task = hs.generate_task(truth, poses=30, seed=11)
    return truth, task.truth_angles, task


@pytest.fixture
def sigint_raises():
    """SIGINT raises KeyboardInterrupt in the main thread (Python's default handler) for the
    test, also where the process was started with SIGINT ignored (a background job of a
    non-interactive shell: then Python installs no handler and Ctrl-C tests cannot see it)."""
    old = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, old)
