"""A UDP flood for the hardening tests: sends the datagrams of FILE (each preceded by its
2-byte little-endian length) round-robin to 127.0.0.1:PORT for SECONDS, from one socket, as
fast as it can or at most RATE datagrams a second, then prints how many it sent and how many
datagrams it received back.

    python tests/tools/udp_flood.py PORT FILE SECONDS [RATE]
"""

from __future__ import annotations

import socket
import sys
import time


def main() -> int:
    port, path, seconds = int(sys.argv[1]), sys.argv[2], float(sys.argv[3])
    rate = float(sys.argv[4]) if len(sys.argv) > 4 else 0.0
    blob = open(path, "rb").read()
    grams: list[bytes] = []
    i = 0
    while i + 2 <= len(blob):
        n = blob[i] | (blob[i + 1] << 8)
        grams.append(blob[i + 2:i + 2 + n])
        i += 2 + n
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.connect(("127.0.0.1", port))
    s.setblocking(False)
    sent = got = 0
    start = time.monotonic()
    end = start + seconds
    k = tried = 0
    while True:
        if rate > 0:  # paced: never ahead of RATE datagrams a second
            ahead = start + tried / rate - time.monotonic()
            if ahead > 0:
                time.sleep(ahead)
        tried += 256
        for _ in range(256):
            try:
                s.send(grams[k])
                sent += 1
            except (BlockingIOError, ConnectionRefusedError):
                pass
            k = (k + 1) % len(grams)
        try:
            while True:
                s.recv(4096)
                got += 1
        except (BlockingIOError, ConnectionRefusedError):
            pass
        if time.monotonic() >= end:
            break
    print(f"{sent} {got}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
