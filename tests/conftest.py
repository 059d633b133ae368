"""Test configuration: tests import the helpers in this folder (``from scenes import make_batch``)."""

import logging
import os
import sys
from pathlib import Path

import pytest
import torch

sys.path.insert(0, str(Path(__file__).parent))
torch.set_num_threads(1)
# Runs the tests start as subprocesses use one thread too (``threads: auto`` leaves OMP_NUM_THREADS
# alone): a thread count read off the machine's load would make their last bits vary between runs.
os.environ.setdefault("OMP_NUM_THREADS", "1")


@pytest.fixture(autouse=True)
def no_console_handlers_left_behind():
    """Remove the console handlers a test's in-process run added to the root logger (Hydra's job
    logging): they write to that test's captured stream, which pytest closes after it, and a later
    test's log line would then print a "--- Logging error ---" into its stderr."""
    root = logging.getLogger()
    before = set(root.handlers)
    yield
    for handler in root.handlers[:]:
        if handler not in before and type(handler) is logging.StreamHandler:
            root.removeHandler(handler)
