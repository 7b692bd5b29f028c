"""The wire of `cpgwalk run --split-hosts` (no ROS): copies Ethernet frames between two
interfaces after a delay, with jitter and loss, as the kernel's netem qdisc would.

    ip netns exec NS python -m walker_sim.cli.run.link_relay --a lp --b lc \\
        --delay-ms 10 --jitter-ms 2 --loss-percent 0.5 --stats FILE

Each frame that arrives on one interface (an AF_PACKET socket on each, the frames it sends
itself left out) is lost with probability ``loss``, else sent out of the other interface
``delay + U(-jitter, +jitter)`` after it arrived, each frame's delay drawn on its own (so
frames may overtake each other, as with netem's jitter). It runs until SIGTERM or SIGINT,
then writes its counts and the delays it achieved (the time from arrival to sending:
``late`` is how far behind its due time a frame went out) to ``--stats``. At
``--priority`` > 0 it runs at SCHED_FIFO with its memory locked. A frame it cannot send
(the interface is down: a link cut) is counted as ``refused`` and dropped.
"""

import argparse
import ctypes
import heapq
import json
import os
import random
import select
import signal
import socket
import sys
import time

ETH_P_ALL = 0x0003
PACKET_OUTGOING = 4
SIOCETHTOOL = 0x8946
ETHTOOL_STXCSUM = 0x17


def tx_checksum_off(ifname: str) -> None:
    """Turn off the transmit checksum offload of ``ifname`` (as ``ethtool -K IF tx off``,
    which is not installed here). A veth leaves the UDP checksum of a sent packet to be
    filled in later (it trusts its peer); a frame this relay copies arrives at the other
    host with the checksum unfilled, and is dropped there. With the offload off the sender
    computes it."""
    import fcntl
    import struct
    value = ctypes.create_string_buffer(struct.pack('II', ETHTOOL_STXCSUM, 0))
    req = struct.pack('16sP', ifname.encode(), ctypes.addressof(value))
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        fcntl.ioctl(s.fileno(), SIOCETHTOOL, req)


def _open(ifname: str) -> socket.socket:
    s = socket.socket(socket.AF_PACKET, socket.SOCK_RAW, socket.htons(ETH_P_ALL))
    s.bind((ifname, 0))
    s.setblocking(False)
    s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 22)
    return s


def _realtime(priority: int) -> None:
    if priority <= 0:
        return
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
        ctypes.CDLL(None, use_errno=True).mlockall(3)
    except OSError as e:
        print('link_relay: SCHED_FIFO %d refused by the host (%s); normal scheduling'
              % (priority, e), file=sys.stderr, flush=True)


class Relay:
    def __init__(self, a, b, delay, jitter, loss, seed=None):
        self.socks = {a: _open(a), b: _open(b)}
        self.other = {self.socks[a]: self.socks[b], self.socks[b]: self.socks[a]}
        self.name = {self.socks[a]: '%s->%s' % (a, b), self.socks[b]: '%s->%s' % (b, a)}
        self.delay, self.jitter, self.loss = delay, jitter, loss
        self.rnd = random.Random(seed)
        self.queue = []         # (due, seq, socket out, frame, arrived)
        self.seq = 0
        self.stop = False
        self.count = {n: {'frames': 0, 'lost': 0, 'sent': 0, 'refused': 0}
                      for n in self.name.values()}
        self.late_max = 0.0
        self.held = []          # sent - arrived [s], a sample

    def receive(self, s) -> None:
        c = self.count[self.name[s]]
        while True:
            try:
                frame, addr = s.recvfrom(65536)
            except BlockingIOError:
                return
            except OSError:         # ENETDOWN: the link was cut (reported once per cut)
                c['down_errors'] = c.get('down_errors', 0) + 1
                return
            if addr[2] == PACKET_OUTGOING:
                continue
            now = time.monotonic()
            c['frames'] += 1
            if self.loss and self.rnd.random() < self.loss:
                c['lost'] += 1
                continue
            due = now + self.delay + (self.rnd.uniform(-self.jitter, self.jitter)
                                      if self.jitter else 0.0)
            self.seq += 1
            heapq.heappush(self.queue, (due, self.seq, s, frame, now))

    def send_due(self) -> None:
        now = time.monotonic()
        while self.queue and self.queue[0][0] <= now:
            due, _, s, frame, arrived = heapq.heappop(self.queue)
            c = self.count[self.name[s]]
            try:
                self.other[s].send(frame)
                c['sent'] += 1
            except OSError:
                c['refused'] += 1
            self.late_max = max(self.late_max, now - due)
            if len(self.held) < 200000:
                self.held.append(now - arrived)
            now = time.monotonic()

    def run(self) -> None:
        socks = list(self.socks.values())
        while not self.stop:
            timeout = 0.2 if not self.queue else max(0.0, self.queue[0][0] - time.monotonic())
            try:
                ready, _, _ = select.select(socks, [], [], timeout)
            except InterruptedError:
                continue
            for s in ready:
                self.receive(s)
            self.send_due()

    def stats(self) -> dict:
        held = sorted(self.held)

        def q(p):
            return 1e3 * held[min(len(held) - 1, int(p * len(held)))] if held else None
        return {'delay_ms': 1e3 * self.delay, 'jitter_ms': 1e3 * self.jitter,
                'loss_percent': 100.0 * self.loss, 'directions': self.count,
                'held_ms': {'p50': q(0.5), 'p99': q(0.99), 'max': 1e3 * held[-1]
                            if held else None},
                'late_max_ms': 1e3 * self.late_max}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog='link_relay')
    p.add_argument('--tx-checksum-off', metavar='IF',
                   help='only turn off IF\'s transmit checksum offload, then exit')
    p.add_argument('--a')
    p.add_argument('--b')
    p.add_argument('--delay-ms', type=float, default=0.0)
    p.add_argument('--jitter-ms', type=float, default=0.0)
    p.add_argument('--loss-percent', type=float, default=0.0)
    p.add_argument('--priority', type=int, default=0)
    p.add_argument('--seed', type=int, default=None)
    p.add_argument('--stats')
    a = p.parse_args(argv)
    if a.tx_checksum_off:
        tx_checksum_off(a.tx_checksum_off)
        return 0
    relay = Relay(a.a, a.b, a.delay_ms * 1e-3, a.jitter_ms * 1e-3, a.loss_percent * 1e-2,
                  a.seed)
    _realtime(a.priority)

    def on_signal(signum, frame):
        relay.stop = True
    signal.signal(signal.SIGTERM, on_signal)
    signal.signal(signal.SIGINT, on_signal)
    with open(a.stats + '.ready', 'w') as fh:
        fh.write(str(os.getpid()))
    relay.run()
    with open(a.stats, 'w') as fh:
        json.dump(relay.stats(), fh)
    return 0


if __name__ == '__main__':
    sys.exit(main())
