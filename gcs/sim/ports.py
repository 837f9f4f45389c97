"""Free UDP port ranges for simulated vehicles, so tests and benchmarks can run side by side."""

from __future__ import annotations

import random
import socket


def free_udp_base(count: int) -> int:
    """A base port such that ``base .. base + count - 1`` are all free for UDP on 0.0.0.0.

    Lets tests that start simulated vehicles run side by side without port clashes.
    """
    rnd = random.Random()
    for _ in range(200):
        base = rnd.randrange(20000, 60000 - count)
        socks = []
        try:
            for p in range(base, base + count):
                s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
                socks.append(s)
                s.bind(("0.0.0.0", p))
            return base
        except OSError:
            continue
        finally:
            for s in socks:
                s.close()
    raise RuntimeError("no free UDP port range found")
