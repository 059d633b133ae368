"""Test configuration: tests import the helpers in this folder (``from scenes import make_batch``)."""

import os
import sys
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).parent))
torch.set_num_threads(1)
# Runs the tests start as subprocesses use one thread too (``threads: auto`` leaves OMP_NUM_THREADS
# alone): a thread count read off the machine's load would make their last bits vary between runs.
os.environ.setdefault("OMP_NUM_THREADS", "1")
