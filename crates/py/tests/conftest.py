"""Shared fixtures: a synthetic subject and its task."""

import pytest

import handsynth as hs


@pytest.fixture(scope="session")
def synthetic():
    """(truth model, angles (m, r), task with truth): a random generic subject (lengths ±15 %,
    axes tilted up to 5° and moved up to 2 mm) seen in 30 frames, exact poses."""
    truth = hs.random_subject(hs.nominal_hand(), seed=11)
    task = hs.generate_task(truth, poses=30, seed=11)
    return truth, task.truth_angles, task
