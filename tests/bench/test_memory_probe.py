"""The run's sampled peak memory counts the workers too (a child's memory, not only its
parent's)."""

from __future__ import annotations

import subprocess
import sys
import time

from bench.memory_probe import TreeMemory


def test_a_childs_memory_is_in_the_peak():
    code = "import numpy as np, time; a = np.ones(40_000_000); print('ready', flush=True); time.sleep(2)"
    with TreeMemory(interval=0.05) as memory:
        child = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
        assert child.stdout.readline().strip() == "ready"
        time.sleep(0.3)
        child.wait(timeout=10)
    assert memory.peak_mb > 300  # the child's 320 MB array, whatever the parent holds
