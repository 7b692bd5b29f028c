"""walker_sim's safety layer, ROS side: a thin adapter over ``core.safety.SafetySupervisor``.

It owns what the supervisor cannot: the parameters (``core.safety.SafetyParams``, declared
on walker_sim), the services ``/walker_sim/emergency_stop`` and ``/walker_sim/reset``
(``std_srvs/srv/Trigger``), the check of who publishes on the command topics, and the
events on ``/diagnostics`` (status name ``walker_sim/safety``, key ``event``: tripped,
accepted_again, emergency_stop, reset, fall, braked, refused, summary). README:
"Deploying", "Safety".

Who publishes: rclpy Jazzy's MessageInfo carries no publisher gid (and the
EventsExecutor takes one-argument callbacks only), so a message cannot be traced to its
writer. The guard asks the graph instead: a command topic ``/cpg_<leg>/command`` is
trusted while it has exactly one publisher and that publisher's node is ``cpg_<leg>``.
With a second publisher on the topic every command on it is refused (the hip's watchdog
then trips: the safe state) until the intruder is gone. The publisher count is looked up
per message (about 2 us); the node names when the count changes, and at each message
while a publisher's node is not known yet (refused until it is: the graph can learn an
endpoint before the name of its node, and the count does not change when the name comes).
"""

import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from std_srvs.srv import Trigger

from cpgwalk_common.ros import params as ros_params
from walker_sim.core import walker_model as wm
from walker_sim.core.safety import SafetyParams, SafetySupervisor, stance_slip

#: the node name the graph gives an endpoint whose node it has not learnt yet (rmw's
#: discovery of the node names can come after the endpoint's own)
UNKNOWN_NODE = '_NODE_NAME_UNKNOWN_'

#: at most one report per this many seconds of refused commands (steady clock) [s]
REFUSAL_REPORT_PERIOD = 1.0
#: commands held per hip while a publisher of its topic has no node name yet (the CPG's
#: defined history, N of them, can arrive then); beyond these they are judged at once
MAX_DEFERRED = 1000


def publisher_trusted(node_names, want: str) -> bool:
    """The trust rule of a command topic: exactly one publisher, and (``want`` not empty)
    its node is ``want``. A node not known yet (:data:`UNKNOWN_NODE`) is not ``want``."""
    return len(node_names) == 1 and (not want or node_names[0] == want)


class SafetyGuard:
    """The safety layer of one walker_sim node (see the module docstring).

    :param node: the walker_sim node (its publishers and clock are used).
    :param legs: the legs, in the order of ``subs``.
    :param subs: the command subscriptions, one per leg.
    """

    def __init__(self, node, legs, subs, leg_length: float, hip_moment_sign: float,
                 params: SafetyParams = None):
        self.node = node
        # (a managed walker_sim declares them once, at construction, and builds the guard
        # at each configure)
        self.params = ros_params.declare(node, SafetyParams) if params is None else params
        self.sup = SafetySupervisor(self.params, node.h, leg_length, hip_moment_sign, legs)
        self.legs = tuple(legs)
        self.subs = dict(zip(self.legs, subs))
        self.applied = {leg: 0.0 for leg in self.legs}
        self._count = {leg: -1 for leg in self.legs}
        self._trusted = {leg: False for leg in self.legs}
        self._why = {leg: 'no publisher yet' for leg in self.legs}
        self._unknown = {leg: False for leg in self.legs}   # a publisher's node not known
        self._deferred = {leg: [] for leg in self.legs}     # their commands, held (admit)
        self.deferred = 0           # how many are held now (the node's cheap check)
        self._refusal_report = -1e9
        self._lockstep_wait = None      # leg list of a lockstep wait reported as a timeout
        self.srv_stop = node.create_service(Trigger, '~/emergency_stop', self._on_stop)
        self.srv_reset = node.create_service(Trigger, '~/reset', self._on_reset)

    # -- parameters -----------------------------------------------------------------------
    def check_set(self, params):
        """(new SafetyParams or None, reason) for a set request (other names ignored)."""
        return ros_params.check_changes(self.params, params)

    def commit(self, new: SafetyParams) -> None:
        self.params = new
        self.sup.set_params(new)
        self._count = {leg: -1 for leg in self.legs}    # judge the publishers again

    # -- events ---------------------------------------------------------------------------
    def publish(self, level, kind, message, **values):
        arr = DiagnosticArray()
        arr.header.stamp = self.node.get_clock().now().to_msg()
        st = DiagnosticStatus(level=level, name='walker_sim/safety', message=message,
                              hardware_id='walker_sim')
        kv = {'event': kind, 'state': self.sup.state_text(), 'period': self.node.walker.k}
        kv.update(values)
        st.values = [KeyValue(key=k, value=str(v)) for k, v in kv.items()]
        arr.status = [st]
        self.node.pub_diag.publish(arr)

    def _event(self, ev, level=DiagnosticStatus.WARN):
        if ev is None:
            return
        # (rclpy fixes the severity per call site: one line per severity)
        log = self.node.get_logger()
        if level >= DiagnosticStatus.ERROR:
            log.error(ev.text)
        elif level >= DiagnosticStatus.WARN:
            log.warning(ev.text)
        else:
            log.info(ev.text)
        self.publish(level, ev.kind, ev.text, leg=ev.leg)

    # -- commands at the door -------------------------------------------------------------
    def _publisher_trusted(self, leg: str) -> bool:
        sub = self.subs[leg]
        n = sub.get_publisher_count()
        if n != self._count[leg] or self._unknown[leg]:
            self._count[leg] = n
            before = self._why[leg]
            want = self.params.command_publisher.replace('{leg}', leg)
            infos = self.node.get_publishers_info_by_topic(sub.topic_name)
            names = sorted('%s/%s' % (i.node_namespace.rstrip('/'), i.node_name)
                           for i in infos)
            self._unknown[leg] = any(i.node_name == UNKNOWN_NODE for i in infos)
            if publisher_trusted([i.node_name for i in infos], want):
                self._trusted[leg], self._why[leg] = True, ''
            else:
                self._trusted[leg] = False
                self._why[leg] = ('%s has %d publishers (%s); allowed: exactly one, the node '
                                  '%s' % (sub.topic_name, len(infos), ', '.join(names) or '-',
                                          want or '(any)'))
                if self._why[leg] != before:        # (not at each look while unknown)
                    self.publish(DiagnosticStatus.ERROR, 'wrong_publisher',
                                 'commands on %s refused: %s' % (sub.topic_name,
                                                                 self._why[leg]),
                                 leg=leg, publishers=', '.join(names))
            if self._trusted[leg] and n == 1 and before:
                self.node.get_logger().info('%s: publisher %s trusted'
                                            % (sub.topic_name, names[0]))
        return self._trusted[leg]

    def publishers_ready(self, on_command=None) -> str:
        """'' once every command topic's publisher is trusted (:func:`publisher_trusted`)
        and its node's name known, else what is missing. The loop starts only then: the
        graph can learn an endpoint before its node's name; a command arriving in between
        is held (:meth:`admit`), and handed to ``on_command`` once all are ready
        (:meth:`readmit`). No diagnostics here: waiting is not a fault."""
        for leg in self.legs:
            sub = self.subs[leg]
            want = self.params.command_publisher.replace('{leg}', leg)
            infos = self.node.get_publishers_info_by_topic(sub.topic_name)
            names = [i.node_name for i in infos]
            if not publisher_trusted(names, want) or UNKNOWN_NODE in names:
                return '%s: publishers %s, waiting for exactly one, the node %s' % (
                    sub.topic_name, ', '.join(names) or '-', want or '(any)')
        if on_command is not None:
            self.readmit(on_command)
        return ''

    def admit(self, leg: str, m, commands, stamp_ns, h_ns) -> bool:
        """Whether the command message ``m`` for ``leg`` may go into the buffer. While a
        publisher of the topic has no node name yet (the graph learns endpoints before
        names), ``m`` is held instead, not refused: :meth:`readmit` hands it back to be
        judged once the names are known (the CPG sends its defined history once, as
        soon as it sees the walker's subscription; refused, a lockstep walker waited for
        it for ever)."""
        trusted = self._publisher_trusted(leg)
        if not trusted and self._unknown[leg] and len(self._deferred[leg]) < MAX_DEFERRED:
            self._deferred[leg].append(m)
            self.deferred += 1
            return False
        from_sample = stamp_ns(m.sample_received) > 0
        why = self.sup.check_command(leg, int(m.step), float(m.effort),
                                     stamp_ns(m.header.stamp), h_ns, int(m.feedback_step),
                                     from_sample, self.node.walker.k,
                                     commands.queued(leg, int(m.step)), trusted)
        if why is None:
            return True
        self._report_refusal(leg, why, m, self._why[leg] if why == 'wrong_publisher' else '')
        return False

    def readmit(self, on_command) -> None:
        """on_command(leg, message) for each held command whose topic's publishers all
        have known node names now, in arrival order (it is judged by :meth:`admit` then)."""
        if not self.deferred:
            return
        for leg in self.legs:
            if self._deferred[leg]:
                self._publisher_trusted(leg)
                if not self._unknown[leg]:
                    held, self._deferred[leg] = self._deferred[leg], []
                    self.deferred -= len(held)
                    for m in held:
                        on_command(leg, m)

    def judge_effort(self, leg: str, values):
        """ros2_control (``nodes.forward_inputs``): None when the array ``values`` for
        ``leg`` may go to the forward controller's buffer, else the refusal (counted): the
        topic's publisher, and a finite effort above max_command."""
        why = None
        if not self._publisher_trusted(leg):
            why = 'wrong_publisher'
        elif len(values) == 1 and abs(values[0]) > self.params.max_command:
            why = 'out_of_range'        # (NaN compares False: the buffer drops it)
        if why is not None:
            self.sup.refuse(leg, why)
        return why

    def report_refusal(self, leg, why, m):
        """Report a refusal decided outside (``nodes.forward_inputs``)."""
        self._report_refusal(leg, why, m, self._why[leg] if why == 'wrong_publisher' else '')

    def _report_refusal(self, leg, why, m, text):
        """At most one report per REFUSAL_REPORT_PERIOD, with the running counts."""
        now = time.monotonic()
        if now - self._refusal_report < REFUSAL_REPORT_PERIOD:
            return
        self._refusal_report = now
        msg = ('refused a command for hip %s (step %d, effort %r): %s%s; refused so far: %d'
               % (leg, m.step, m.effort, why, ' (%s)' % text if text else '',
                  self.sup.counts()['refused']))
        self.node.get_logger().error(msg)
        self.publish(DiagnosticStatus.ERROR, 'refused', msg, leg=leg, reason=why,
                     **self.sup.counts())

    # -- per period -----------------------------------------------------------------------
    def arm(self):
        self.sup.arm(time.monotonic())

    def apply(self, right, left):
        """The moments (M_r, M_l) [N m] to apply this period for the buffer's ``right`` and
        ``left`` (``command_buffer.Applied``), after the watchdog and the limits."""
        y = self.node.walker.y
        now = time.monotonic()
        out = []
        for leg, a, th, om in (('right', right, y[wm.TH_R], y[wm.OM_R]),
                               ('left', left, y[wm.TH_L], y[wm.OM_L])):
            self._event(self.sup.watchdog(leg, a.fresh, now))
            m = self.sup.limit(leg, a.effort, th, om)
            self.applied[leg] = m
            out.append(m)
        if self.sup.events:             # a controlled stop ended (stop_category 1)
            for ev in self.sup.take_events():
                self._event(ev, DiagnosticStatus.WARN)
        return out[0], out[1]

    def fall(self, model, signs):
        """After a period: the fall check on the new state; the reason when it latched."""
        y = self.node.walker.y
        l = self.sup.leg_length
        right, left = model.stance_flags(signs)
        slip = 0.0
        if right:
            slip = stance_slip(y[wm.VX_H], y[wm.TH_R], y[wm.OM_R], l)
        if left:
            slip = max(slip, stance_slip(y[wm.VX_H], y[wm.TH_L], y[wm.OM_L], l))
        # the hip's height above the lower floor level (a step or rough ground moves the
        # floor, as the model's own fall threshold follows it: a survived step down is no
        # sunken hip); 0 - 0 on level ground, the height as before
        p = self.node.walker.p
        floor = min(float(p[wm.P_FLOOR_R]), float(p[wm.P_FLOOR_L]))
        ev = self.sup.fall_check(time.monotonic(), float(y[wm.Y_H]) - floor,
                                 float(y[wm.TH_R]), float(y[wm.TH_L]), slip)
        if ev is None:
            return None
        self._event(ev, DiagnosticStatus.ERROR)
        return self.sup.fallen

    def lockstep_waiting(self, missing, waited: float):
        """Lockstep: the walker has waited ``waited`` s for the legs ``missing``; past
        cmd_timeout this is reported (once per wait) as a timeout, the walker keeps
        waiting."""
        if self._lockstep_wait is not None or waited <= self.params.cmd_timeout \
                or not self.sup.armed:
            return
        self._lockstep_wait = list(missing)
        for leg in missing:
            self.sup.hips[leg].trips += 1
            self.publish(DiagnosticStatus.WARN, 'tripped', 'hip %s: no command for %.4f s '
                         '(> cmd_timeout = %g s); lockstep: waiting for it'
                         % (leg, waited, self.params.cmd_timeout), leg=leg, mode='lockstep')

    def lockstep_done(self):
        if self._lockstep_wait is None:
            return
        for leg in self._lockstep_wait:
            self.publish(DiagnosticStatus.OK, 'accepted_again', 'hip %s: commands accepted '
                         'again' % leg, leg=leg, mode='lockstep')
        self._lockstep_wait = None

    def safe_state(self):
        """walker_sim inactive (lifecycle): no torque on either hip this period; the rate
        limit starts from zero when it is active again."""
        for leg in self.legs:
            self.applied[leg] = 0.0
            self.sup.hips[leg].applied = 0.0
        return 0.0, 0.0

    def close(self):
        """Remove the services (lifecycle cleanup)."""
        self.node.destroy_service(self.srv_stop)
        self.node.destroy_service(self.srv_reset)

    def summary(self):
        """Key-values for the final report."""
        c = self.sup.counts()
        c['safety_state'] = self.sup.state_text()
        return c

    # -- services -------------------------------------------------------------------------
    def _on_stop(self, request, response):
        self._event(self.sup.emergency_stop(time.monotonic()), DiagnosticStatus.ERROR)
        response.success = True
        response.message = ('emergency stop latched: %s on both hips until reset'
                            % self.sup.stop_text())
        return response

    def _on_reset(self, request, response):
        y = self.node.walker.y
        ok, why, ev = self.sup.reset(time.monotonic(), float(y[wm.Y_H]) / self.sup.leg_length,
                                     float(y[wm.TH_R]), float(y[wm.TH_L]))
        if ok:
            self._event(ev, DiagnosticStatus.OK)
            response.message = ev.text
        else:
            response.message = 'reset refused: %s' % why
            self.node.get_logger().warning(response.message)
        response.success = ok
        return response

