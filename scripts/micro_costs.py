"""Per-call costs behind the README's performance notes, measured in one command.

Run with ``scripts/cpgwalk python scripts/micro_costs.py`` (about 20 s). Prints, in
microseconds: one walker control period (WalkerStepper.step) with the integrator bound to
the model and through numba's first-class-function dispatch; one entry of the
EventsExecutor with nothing to do; and one JointState publication without a reader and
with a reader in another process (a child of this script, on a domain of its own).
"""

import os
import subprocess
import sys
import time


def per_call(fn, n):
    fn()
    t0 = time.perf_counter()
    for _ in range(n):
        fn()
    return (time.perf_counter() - t0) / n * 1e6


def walker_costs():
    from walker_sim.loop.passive_gait import default_initial_state
    from walker_sim.core.radau import Radau
    from walker_sim.core.walker_params import WalkerParams
    from walker_sim.core.walker_stepper import WalkerStepper
    p = WalkerParams(hip_stiffness=10.0)
    y0, _, _ = default_initial_state(p)
    bound = WalkerStepper(p, 1e-3, y0)
    free = WalkerStepper(p, 1e-3, y0)
    free.integ = Radau(free.model, rtol=1e-8)           # no bound integrator
    free.integ.reset(0.0, y0, free.p)
    return (per_call(lambda: bound.step(0.0, 0.0), 2000),
            per_call(lambda: free.step(0.0, 0.0), 2000))


def subscriber(seconds):
    import rclpy
    from rclpy.experimental import EventsExecutor
    from rclpy.task import Future
    from sensor_msgs.msg import JointState
    from cpgwalk_common.ros.qos import sample_qos
    rclpy.init()
    node = rclpy.create_node('micro_sub')
    node.create_subscription(JointState, 'micro_js', lambda m: None, sample_qos(10000))
    ex = EventsExecutor()
    ex.add_node(node)
    try:
        ex.spin_until_future_complete(Future(), timeout_sec=seconds)
    except (KeyboardInterrupt, Exception):
        pass                        # terminated by the parent


def ros_costs():
    import rclpy
    from rclpy.experimental import EventsExecutor
    from rclpy.task import Future
    from sensor_msgs.msg import JointState
    from cpgwalk_common.ros.qos import sample_qos
    rclpy.init()
    node = rclpy.create_node('micro_pub')
    ex = EventsExecutor()
    ex.add_node(node)
    idle = per_call(lambda: ex.spin_until_future_complete(Future(), timeout_sec=0.0), 500)
    pub = node.create_publisher(JointState, 'micro_js', sample_qos(10000))
    msg = JointState(name=['left_hip', 'right_hip'], position=[0.1, 0.2],
                     velocity=[0.3, 0.4], effort=[0.0, 0.0])
    alone = per_call(lambda: pub.publish(msg), 3000)
    child = subprocess.Popen([sys.executable, __file__, '--subscriber'], env=os.environ)
    try:
        t0 = time.monotonic()
        while pub.get_subscription_count() < 1 and time.monotonic() - t0 < 20:
            time.sleep(0.05)
        time.sleep(0.5)
        remote = per_call(lambda: pub.publish(msg), 3000)
    finally:
        child.terminate()
        child.wait()
    rclpy.shutdown()
    return idle, alone, remote


def main():
    if '--subscriber' in sys.argv:
        subscriber(30.0)
        return
    os.environ.setdefault('ROS_DOMAIN_ID', str(200 + os.getpid() % 30))
    w_bound, w_free = walker_costs()
    idle, alone, remote = ros_costs()
    print('walker period (WalkerStepper.step, K_h = 10): %.1f us bound, %.1f us through '
          'first-class dispatch' % (w_bound, w_free))
    print('EventsExecutor entry with nothing to do: %.1f us' % idle)
    print('JointState publication: %.1f us without a reader, %.1f us with a reader in '
          'another process' % (alone, remote))


if __name__ == '__main__':
    main()
