"""Progress lines for long stages (to stderr, which the pipeline sends to logs/)."""

from __future__ import annotations

import sys
import time


class Progress:
    """Prints 'label: done/total (pct) elapsed, eta' at most every `min_interval` seconds."""

    def __init__(self, label: str, min_interval: float = 2.0, stream=None):
        self.label, self.min_interval = label, min_interval
        self.stream = stream or sys.stderr
        self.t0 = self.last = time.perf_counter()

    def __call__(self, done: int, total: int) -> None:
        now = time.perf_counter()
        if now - self.last < self.min_interval and done < total:
            return
        self.last = now
        el = now - self.t0
        eta = el / done * (total - done) if done else float("nan")
        print(f"{self.label}: {done}/{total} ({100 * done / max(total, 1):.0f}%) {el:.1f}s elapsed, eta {eta:.1f}s",
              file=self.stream, flush=True)

    def note(self, msg: str) -> None:
        print(f"{self.label}: {msg} [{time.perf_counter() - self.t0:.1f}s]", file=self.stream, flush=True)
