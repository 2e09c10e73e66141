"""Shared short slices of the embedded Dataset 6 for the evaluation tests."""

from __future__ import annotations

import pytest


@pytest.fixture(scope='session')
def ds6():
    """The embedded Dataset 6 (loaded once)."""
    from dmv_sched.io.utias import load_dataset

    return load_dataset('embedded')


@pytest.fixture(scope='session')
def short_real(ds6):
    """30 s of Dataset 6 from 600 s with its real (sparse) measurements."""
    return ds6.slice(600, 30)


@pytest.fixture(scope='session')
def short_synth(short_real):
    """The same 30 s with synthetic inter-robot measurements at 1 Hz (m = 4 candidates)."""
    from dmv_sched.io.synthetic import synthesize_measurements

    return synthesize_measurements(short_real, 1.0, seed=3)
