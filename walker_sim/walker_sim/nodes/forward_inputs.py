"""walker_sim's command side with ``command_interface:=ros2_control``: a thin ROS adapter
over ``core.forward_command.ForwardCommandBuffer``.

It subscribes each hip's ``/<effort_controller>/commands`` (std_msgs/Float64MultiArray,
reliable, as deep as the other sample topics) and, for the delay measurement only, the
CPGs' records on ``/cpg_<leg>/command`` (never applied). The safety layer judges each
array first: the publisher (exactly one, the node ``cpg_<leg>``, as in the stamped mode)
and |tau| <= max_command; what the forward controller itself refuses (non-finite values,
a wrong length) the buffer counts. Refusals are reported as in the stamped mode
(``event: refused`` on /diagnostics, at most one a second).
"""

import time
import types

from cpg_msgs.msg import HipEffortCommand
from std_msgs.msg import Float64MultiArray

from cpgwalk_common.ros.qos import latched_qos, sample_qos
from cpgwalk_common.stamps import stamp_ns
from walker_sim.core.command_buffer import LEGS
from walker_sim.core.forward_command import FORWARD_REFUSALS, Record


def commands_topic(pattern: str, leg: str) -> str:
    """``/<controller>/commands`` of a hip ({leg} substituted)."""
    return '/%s/commands' % pattern.replace('{leg}', leg).lstrip('/')


class ForwardInputs:
    """The subscriptions and callbacks of the ros2_control command side (module docstring).

    :param node: the walker_sim node (its ``commands``, ``guard``, ``walker``, ``wake``).
    :param depth: the queue depth.
    """

    def __init__(self, node, depth: int):
        self.node = node
        pattern = node.opts.effort_controller
        self.subs = [node.create_subscription(
            Float64MultiArray, commands_topic(pattern, leg),
            lambda m, leg=leg: self._on_array(leg, m), sample_qos(depth)) for leg in LEGS]
        self.record_subs = [node.create_subscription(
            HipEffortCommand, '/cpg_%s/command' % leg,
            lambda m, leg=leg: self._on_record(leg, m), latched_qos(depth)) for leg in LEGS]

    def _on_record(self, leg, m):
        # (a record of no sample says feedback_step = its own step: ros2_control_output)
        fb = int(m.feedback_step) if m.feedback_step < m.step else -1
        self.node.commands.record(leg, Record(float(m.effort), fb,
                                              stamp_ns(m.sample_received),
                                              stamp_ns(m.published), int(m.step)))

    def _on_array(self, leg, m):
        node = self.node
        received = time.time_ns()
        data = m.data
        guard = node.guard
        try:
            why = guard.judge_effort(leg, data)
        except Exception:
            if node.context.ok():      # (shutting down: nothing to judge any more)
                raise
            return
        if why is None:
            why = node.commands.array(leg, data, received, node.walker.k)
            if why == 'non_finite':
                guard.sup.refuse(leg, why)
        else:
            node.commands.skip(leg)     # (counted all the same: the n-th is period n's)
        if why is not None:
            shown = types.SimpleNamespace(step=node.walker.k, effort=list(data))
            guard.report_refusal(leg, why, shown)
        node.wake_if_complete()

    def destroy(self):
        for sub in self.subs + self.record_subs:
            self.node.destroy_subscription(sub)
        self.subs = self.record_subs = []

    def summary(self, control_period: float) -> dict:
        """Key-values for the final report: the interface, the effective feedback delay
        [ms] (min, p50, p99, max, over how many leg-periods), the forward refusals."""
        c = self.node.commands
        d = c.delay_stats(control_period)
        out = {'command_interface': 'ros2_control',
               'feedback_delay_min_ms': '%.6f' % d['min'],
               'feedback_delay_p50_ms': '%.6f' % d['p50'],
               'feedback_delay_p99_ms': '%.6f' % d['p99'],
               'feedback_delay_max_ms': '%.6f' % d['max'],
               'feedback_delay_periods': d['n'], 'feedback_delay_unknown': d['unknown'],
               'records_mismatched': c.mismatched}
        for leg in LEGS:
            for r in FORWARD_REFUSALS:
                out['forward_%s_%s' % (r, leg)] = c.refused[leg][r]
        return out
