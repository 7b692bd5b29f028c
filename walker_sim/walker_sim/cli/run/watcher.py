"""`cpgwalk run`'s own node (rclpy): the strides from ``/gait/metrics``, the diagnostics,
the disturbances walker_sim applied (``/walker_sim/disturbance``) and the monitor's
recovery from each (``monitor/recovery``), and walker_sim's final report or how its walk
ended.

walker_sim reports the end of its walk on ``/diagnostics`` as key-values (``outcome``,
``reason``); :func:`walker_outcome` reads them, and falls back to the text of walker_sim
before that contract ('the walker stopped: ...').
"""

import dataclasses
import struct
import time
from typing import Dict, List, Optional, Tuple

from rclpy.node import Node

from walker_sim.cli.run.plan import WATCHER_NODE
from walker_sim.cli.run.report import disturbance_dict, metrics_dict, recovery_dict, stride_line

WALKER_STOPPED = 'the walker stopped: '   # walker_sim's old diagnostic text (fallback)


@dataclasses.dataclass(frozen=True)
class WalkerOutcome:
    """How walker_sim said its walk ended (not 'finished'): its outcome and reason."""

    outcome: str            # 'fall', 'chattering', 'no_stride', 'backwards', ...; '' if old
    reason: str
    structured: bool        # from the key-values (True) or parsed from the text (False)


def level_of(status) -> int:
    return status.level[0] if isinstance(status.level, bytes) else int(status.level)


def walker_outcome(status) -> Optional[WalkerOutcome]:
    """The end of the walk reported in a walker_sim DiagnosticStatus, if it reports one:
    the key-values ``outcome`` and ``reason``; else (walker_sim before the contract) the
    text after 'the walker stopped: ' in the message. None for anything else."""
    if status.name != 'walker_sim':
        return None
    kv = {v.key: v.value for v in status.values}
    outcome = kv.get('outcome', '')
    if outcome and outcome != 'finished':
        reason = kv.get('reason') or status.message or 'the walker stopped (%s)' % outcome
        return WalkerOutcome(outcome, reason, True)
    if not outcome and WALKER_STOPPED in status.message:
        return WalkerOutcome('', status.message.split(WALKER_STOPPED, 1)[1], False)
    return None


class Watcher(Node):
    """The orchestrator's own node: the strides from /gait/metrics, the diagnostics, and
    walker_sim's final report ('finished' key-values) or how its walk ended."""

    def __init__(self, context, say=None, mode='lockstep', clock=False):
        super().__init__(WATCHER_NODE, context=context)
        self.say = say                  # prints progress (None: quiet, as with --json)
        self.mode = mode                # the stride line's latency part follows it
        self.strides: List[dict] = []
        self.diagnostics: List[str] = []
        self.sim_report: Dict[str, str] = {}
        self.walker_outcome: Optional[WalkerOutcome] = None
        self.disturbances: List[dict] = []      # what walker_sim applied, as it came
        self.recovery: List[dict] = []          # the monitor's watch of each, as it ended
        self.events: List[Tuple[float, str, Dict[str, str]]] = []  # (monotonic, node, kv)
        from cpg_msgs.msg import Disturbance, GaitMetrics
        from diagnostic_msgs.msg import DiagnosticArray
        from cpgwalk_common.ros.qos import latched_qos
        self.create_subscription(GaitMetrics, '/gait/metrics', self.on_metrics,
                                 latched_qos())
        self.create_subscription(Disturbance, '/walker_sim/disturbance',
                                 self.on_disturbance, latched_qos())
        self.create_subscription(DiagnosticArray, '/diagnostics', self.on_diagnostics, 100)
        self.sim_time = None            # [s] the last /clock (with ``clock``: a link cut)
        if clock:
            from rosgraph_msgs.msg import Clock
            from cpgwalk_common.ros.qos import best_effort_qos
            self.create_subscription(Clock, '/clock', self.on_clock, best_effort_qos(1),
                                     raw=True)

    def on_clock(self, data) -> None:
        """/clock as raw CDR (4-byte header, int32 sec, uint32 nanosec): cheap at 1 kHz."""
        if len(data) >= 12:
            sec, nsec = struct.unpack_from('<iI', data, 4)
            self.sim_time = sec + 1e-9 * nsec

    def on_metrics(self, msg) -> None:
        d = metrics_dict(msg)
        self.strides.append(d)
        if self.say:
            self.say(stride_line(d, self.mode))

    def on_disturbance(self, msg) -> None:
        self.disturbances.append(disturbance_dict(msg))

    def on_diagnostics(self, arr) -> None:
        for st in arr.status:
            self.on_status(st)

    def on_status(self, st) -> None:
        kv = {v.key: v.value for v in st.values}
        if 'event' in kv:
            self.events.append((time.monotonic(), st.name, kv))
        if st.name == 'walker_sim' and (st.message.startswith('finished')
                                        or kv.get('outcome') == 'finished'):
            self.sim_report.update(kv)
        ended = walker_outcome(st)
        if ended is not None and (ended.structured or self.walker_outcome is None
                                  or not self.walker_outcome.structured):
            self.walker_outcome = ended     # the key-values win over the text
        level = level_of(st)
        event = kv.get('event') == 'parameter_change'
        if event and self.say:
            self.say('parameter change: %s: %s' % (st.name, st.message))
        recovery = st.name == 'monitor/recovery'    # after a disturbance (core.recovery)
        if recovery:
            self.recovery.append(recovery_dict(kv))
        if level >= 1 or st.name == 'walker_sim' or event or recovery:
            self.diagnostics.append('%s: %s' % (st.name, st.message))
            if (level >= 1 or recovery) and self.say:
                self.say('diagnostics: %s: %s' % (st.name, st.message))

    def node_names(self) -> set:
        return {n for n, _ in self.get_node_names_and_namespaces()}
