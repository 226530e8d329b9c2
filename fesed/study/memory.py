"""Peak resident memory of this process over a block of code (Linux ``VmHWM``).

Writing ``5`` to ``/proc/self/clear_refs`` resets the high-water mark to the current resident
set (Linux >= 4.0), so consecutive study points each get their own peak; where that is not
possible the process's lifetime peak (``ru_maxrss``) is reported instead, and said so. The
peak includes what the process holds before the point (the imported stack, about 270 MB per
rank here, and heap an earlier point left that ``malloc_trim`` could not return).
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


def _release():
    """Give freed heap back to the OS (glibc ``malloc_trim``) after collecting garbage, so the
    resident set at the start of a point holds no memory an earlier point left behind."""
    import ctypes
    import gc

    gc.collect()
    try:
        ctypes.CDLL("libc.so.6").malloc_trim(0)
    except (OSError, AttributeError):
        pass


def _reset():
    _release()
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

