"""Time stamps as integer nanoseconds: one helper for every conversion in the workspace.

``builtin_interfaces/Time`` holds (sec, nanosec); sim time in this workspace is a whole
number of control periods, t_k = k h, so every stamp is computed from integers and never
rounds. Pure Python (no rclpy import): bag tools use it too.
"""

NS_PER_S = 1_000_000_000


def period_ns(h: float) -> int:
    """The control period h [s] as whole nanoseconds; ValueError if it is not one."""
    ns = int(round(h * 1e9))
    if ns <= 0 or abs(ns - h * 1e9) > 1e-3:
        raise ValueError('control_period = %r s is not a positive whole number of '
                         'nanoseconds' % (h,))
    return ns


def split_ns(ns: int):
    """(sec, nanosec) of a time in nanoseconds (>= 0)."""
    return divmod(int(ns), NS_PER_S)


def set_stamp(stamp, ns: int) -> None:
    """Write ``ns`` nanoseconds into a Time-like object (fields sec, nanosec) in place."""
    stamp.sec, stamp.nanosec = divmod(int(ns), NS_PER_S)


def stamp_ns(stamp) -> int:
    """A Time-like object (sec, nanosec) as integer nanoseconds."""
    return stamp.sec * NS_PER_S + stamp.nanosec


def stamp_seconds(stamp) -> float:
    """A Time-like object as float seconds."""
    return stamp.sec + 1e-9 * stamp.nanosec


def seconds_ns(t: float) -> int:
    """A time in float seconds as the nearest integer nanoseconds."""
    return int(round(t * 1e9))
