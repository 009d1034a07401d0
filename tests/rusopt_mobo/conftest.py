"""Shared settings for the rusopt_mobo tests."""

import pytest
import torch

from rusopt_mobo import available_acquisitions, unregister_acquisition


@pytest.fixture(autouse=True)
def _single_intra_op_thread():
    # The GPs here are tiny (n < 50): torch's intra-op thread pool only adds overhead, and on a
    # busy 2-core machine it slows each fit by an order of magnitude. Restored after each test.
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


@pytest.fixture
def plugin_names():
    """Names registered by a test, removed afterwards so tests stay independent."""
    names = []
    yield names
    for name in names:
        if name in available_acquisitions():
            unregister_acquisition(name)
