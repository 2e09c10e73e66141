"""Fixtures of the learning tests: the embedded Dataset 6, loaded once."""

import pytest


@pytest.fixture(scope='session')
def dataset6():
    from dmv_sched.io.utias import load_dataset

    return load_dataset('embedded')
