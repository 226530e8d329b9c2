"""Peak resident memory of this process over a block of code (Linux ``VmHWM``).

Writing ``5`` to ``/proc/self/clear_refs`` resets the high-water mark to the current resident
set (Linux >= 4.0), so consecutive study points each get their own peak; where that is not
possible the process's lifetime peak (``ru_maxrss``) is reported instead, and said so.
"""

import resource


def _hwm_mb():
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return None


def _reset():
    try:
        with open("/proc/self/clear_refs", "w") as f:
            f.write("5")
        return True
    except OSError:
        return False


class PeakMemory:
    """``with PeakMemory() as m: ...`` then ``m.mb`` (MB) and ``m.scoped`` (False: lifetime peak)."""

    def __enter__(self):
        self.scoped = _reset() and _hwm_mb() is not None
        self.mb = None
        return self

    def __exit__(self, *exc):
        hwm = _hwm_mb() if self.scoped else None
        self.mb = hwm if hwm is not None else resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
        return False

