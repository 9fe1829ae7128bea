"""Times pyankle.read_log against the official `mcap` package on the same recorded file.

    python crates/pyankle/bench/bench_read_log.py FILE.mcap [--repeats N]

Prints the median wall time of: pyankle.read_log (all channels decoded to numpy columns), and
mcap's make_reader().iter_messages() (raw messages only, no decoding), and their ratio.
"""

from __future__ import annotations

import argparse
import statistics
import time

from mcap.reader import make_reader

import pyankle


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("file")
    ap.add_argument("--repeats", type=int, default=5)
    a = ap.parse_args()

    def t_read_log() -> float:
        t = time.perf_counter()
        log = pyankle.read_log(a.file)
        n = sum(len(c["log_time_s"]) for c in log.channels.values())
        assert n > 0
        return time.perf_counter() - t

    def t_mcap() -> float:
        t = time.perf_counter()
        with open(a.file, "rb") as f:
            n = sum(1 for _ in make_reader(f).iter_messages())
        assert n > 0
        return time.perf_counter() - t

    r = [t_read_log() for _ in range(a.repeats)]
    m = [t_mcap() for _ in range(a.repeats)]
    with open(a.file, "rb") as f:
        s = make_reader(f).get_summary()
    n = s.statistics.message_count if s and s.statistics else 0
    print(f"file: {a.file} ({n} messages)")
    print(f"pyankle.read_log (decoded columns): median {statistics.median(r) * 1e3:8.1f} ms")
    print(f"mcap iter_messages (raw bytes):     median {statistics.median(m) * 1e3:8.1f} ms")
    print(f"ratio mcap / read_log: {statistics.median(m) / statistics.median(r):.1f}x")


if __name__ == "__main__":
    main()
