"""The sweep's progress line."""

import sys
import time as _time

import numpy as np


def _sweep_progress(n_members, n_steps, stream=sys.stderr):
    """Progress per batch with the sweep's ETA (from the member-steps since the first
    report, whose chunk held the compilation); on a non-terminal, a line every 10 s and
    at the end of each batch."""
    total = n_members * n_steps
    start, last = {}, [-np.inf]
    interactive = stream.isatty()

    def report(batch, n_batch, members, step_done):
        now = _time.perf_counter()
        done = members.start * n_steps + (members.stop - members.start) * step_done
        if not start:
            start.update(time=now, done=done)
        end_of_batch = step_done >= n_steps
        if not interactive and not end_of_batch and now - last[0] < 10.0:
            return
        last[0] = now
        rate = (now - start["time"]) / max(done - start["done"], 1)
        eta = f"ETA {rate * (total - done):7.1f} s" if done > start["done"] else ""
        stream.write(
            ("\r" if interactive else "")
            + f"  batch {batch + 1}/{n_batch} (members {members.start}-{members.stop - 1}): "
            f"step {step_done:>7d}/{n_steps}  ({100 * done / total:5.1f}% of the sweep)  {eta}"
        )
        if end_of_batch or not interactive:
            stream.write("\n")
        stream.flush()

    return report
