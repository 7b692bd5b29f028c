"""The walker as a stick figure for RViz / Foxglove (ROS layer: builds messages only).

``visualization_msgs/MarkerArray`` in frame 'ground', the model's own frame: x along the
ground (downhill), z normal to it (the model's y), y out of the walking plane. The ground
line, both legs, the hip, and the feet (green while in stance); the geometry comes from
the walker's state and :meth:`WalkerModel.feet` (Eq. B.2).

:func:`ground_transform` is the ``/tf_static`` that places 'ground' in 'world' (z up,
gravity along -z): a rotation about y by the slope, as tf2's static broadcaster
publishes it, so RViz and Foxglove show the figure in 'world' with no transform made by
hand.
"""

import math

from geometry_msgs.msg import Point, TransformStamped
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

from cpgwalk_common.stamps import set_stamp

WORLD_FRAME, GROUND_FRAME = 'world', 'ground'

GROUND, LEG_RIGHT, LEG_LEFT, HIP, FOOT_RIGHT, FOOT_LEFT = range(6)
_GREY, _RED, _BLUE, _BLACK = (0.4, 0.4, 0.4), (0.85, 0.2, 0.2), (0.2, 0.35, 0.85), \
    (0.1, 0.1, 0.1)
_STANCE, _SWING = (0.1, 0.7, 0.2), (0.6, 0.6, 0.6)


def _marker(mid, mtype, scale, color, t_ns, points=()):
    m = Marker()
    m.header.frame_id = GROUND_FRAME
    set_stamp(m.header.stamp, t_ns)
    m.ns = 'walker'
    m.id = mid
    m.type = mtype
    m.action = Marker.ADD
    m.pose.orientation.w = 1.0
    m.scale.x = m.scale.y = m.scale.z = scale
    m.color = ColorRGBA(r=color[0], g=color[1], b=color[2], a=1.0)
    m.points = list(points)
    return m


def stick_figure(t_ns: int, slope: float, hip, feet, stance) -> MarkerArray:
    """The markers at sim time ``t_ns`` [ns] for the hip (x, y), the feet
    (x_fr, y_fr, x_fl, y_fl) in the ground frame [m] and the stance flags (right, left).
    ``slope`` [rad] is not needed here (the transform carries it); kept for callers."""
    def point(x, y):
        return Point(x=float(x), y=0.0, z=float(y))
    p_hip = point(*hip)
    p_fr = point(feet[0], feet[1])
    p_fl = point(feet[2], feet[3])
    x0 = hip[0]
    out = MarkerArray()
    out.markers = [
        _marker(GROUND, Marker.LINE_STRIP, 0.01, _GREY, t_ns,
                [point(x0 - 2.0, 0.0), point(x0 + 2.0, 0.0)]),
        _marker(LEG_RIGHT, Marker.LINE_LIST, 0.02, _RED, t_ns, [p_hip, p_fr]),
        _marker(LEG_LEFT, Marker.LINE_LIST, 0.02, _BLUE, t_ns, [p_hip, p_fl]),
    ]
    hm = _marker(HIP, Marker.SPHERE, 0.12, _BLACK, t_ns)
    hm.pose.position = p_hip
    out.markers.append(hm)
    for mid, foot, on in ((FOOT_RIGHT, p_fr, stance[0]), (FOOT_LEFT, p_fl, stance[1])):
        fm = _marker(mid, Marker.SPHERE, 0.05, _STANCE if on else _SWING, t_ns)
        fm.pose.position = foot
        out.markers.append(fm)
    return out


def ground_transform(t_ns: int, slope: float):
    """``tf2_msgs/TFMessage`` with the transform world -> ground at sim time ``t_ns``:
    a point (x, 0, z) of the ground frame is (x cos a + z sin a, 0, -x sin a + z cos a)
    in the world, a = slope [rad] (downhill along +x), i.e. a rotation by a about y."""
    from tf2_msgs.msg import TFMessage
    tf = TransformStamped()
    set_stamp(tf.header.stamp, t_ns)
    tf.header.frame_id = WORLD_FRAME
    tf.child_frame_id = GROUND_FRAME
    tf.transform.rotation.y = math.sin(0.5 * slope)
    tf.transform.rotation.w = math.cos(0.5 * slope)
    return TFMessage(transforms=[tf])
