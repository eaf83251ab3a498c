"""Freed memory kept for reuse (ilcrun._memory): records of equal size stop faulting in new pages."""

import subprocess
import sys

import pytest

PROBE = """
import resource, sys
import numpy as np
if sys.argv[1] == "keep":
    from ilcrun._memory import keep_freed_memory
    assert keep_freed_memory()
x = np.ones(100_000)
before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
for _ in range(40):     # an iteration's temporaries: records of 800 kB, made, filled and freed
    y = x * 2.0
    z = y + x
    del y, z
print(resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before)
"""


def _faults(mode):
    r = subprocess.run([sys.executable, "-c", PROBE, mode], capture_output=True, text=True, check=True)
    return int(r.stdout)


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc's malloc")
def test_freed_records_are_reused_instead_of_mapped_again():
    plain, kept = _faults("plain"), _faults("keep")
    assert plain > 40 * 150         # each new 800 kB record: about 200 new pages
    assert kept < plain / 10        # the first records' pages, then reuse


def test_calling_it_again_is_harmless():
    from ilcrun._memory import keep_freed_memory

    first = keep_freed_memory()
    assert keep_freed_memory() == first
