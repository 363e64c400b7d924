"""learning.allocator: glibc keeps freed blocks, and sampling gives the very same batch after.

Run in a child process: the setting is process-wide, and the test session should keep its
own allocator as it is."""

import platform
import subprocess
import sys

CHILD = """
import numpy as np
from learning.allocator import keep_freed_memory
from learning.replay import EpisodeBuffer

def episode(rng, steps=5, n=2, actions=4, obs=3):
    return {"obs": rng.random((steps + 1, n, obs)).astype(np.float16),
            "state": rng.random((steps + 1, 4)).astype(np.float16),
            "avail": rng.random((steps + 1, n, actions)) < 0.5,
            "acted": rng.random((steps, n, actions)) < 0.5,
            "actions": rng.integers(0, actions, (steps, n)),
            "reward": rng.random((steps, n)).astype(np.float32),
            "comply": rng.random((steps, n)).astype(np.float32),
            "alive": np.ones((steps, n), bool), "done": np.zeros((steps, n), bool),
            "team_comply": np.zeros(steps, np.float32), "terminated": np.zeros(steps, bool)}

rng = np.random.default_rng(0)
buf = EpisodeBuffer(4, 5)
for _ in range(4):
    buf.add(episode(rng))
before = buf.sample(3, np.random.default_rng(1))
agreed = keep_freed_memory()
after = buf.sample(3, np.random.default_rng(1))
assert before.keys() == after.keys()
for key in before:
    assert np.array_equal(before[key], after[key]), key
print(agreed)
"""


def test_keep_freed_memory_changes_no_sample():
    out = subprocess.run([sys.executable, "-c", CHILD], capture_output=True, text=True,
                         timeout=300, check=False)
    assert out.returncode == 0, out.stderr[-2000:]
    agreed = out.stdout.strip() == "True"
    assert agreed or platform.libc_ver()[0] != "glibc"
