"""The walker as a stick figure for RViz / Foxglove (ROS layer: builds messages only).

``visualization_msgs/MarkerArray`` in frame 'world' (z up, gravity -z): the sloped ground
under the walker, both legs, the hip, and the feet (green while in stance). The geometry
comes from the walker's state and :meth:`WalkerModel.feet` (Eq. B.2); nothing is computed
here but the rotation from the ground frame (x downhill along the ground, y normal to it)
into the world frame.
"""

import math

from geometry_msgs.msg import Point
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

from cpg_controller.ros.stamps import set_stamp

GROUND, LEG_RIGHT, LEG_LEFT, HIP, FOOT_RIGHT, FOOT_LEFT = range(6)
_GREY, _RED, _BLUE, _BLACK = (0.4, 0.4, 0.4), (0.85, 0.2, 0.2), (0.2, 0.35, 0.85), \
    (0.1, 0.1, 0.1)
_STANCE, _SWING = (0.1, 0.7, 0.2), (0.6, 0.6, 0.6)


def _marker(mid, mtype, scale, color, t_ns, points=()):
    m = Marker()
    m.header.frame_id = 'world'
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
    (x_fr, y_fr, x_fl, y_fl) in the ground frame [m] and the stance flags (right, left)."""
    ca, sa = math.cos(slope), math.sin(slope)

    def world(x, y):
        return Point(x=x * ca + y * sa, y=0.0, z=-x * sa + y * ca)
    p_hip = world(*hip)
    p_fr = world(feet[0], feet[1])
    p_fl = world(feet[2], feet[3])
    x0 = hip[0]
    out = MarkerArray()
    out.markers = [
        _marker(GROUND, Marker.LINE_STRIP, 0.01, _GREY, t_ns,
                [world(x0 - 2.0, 0.0), world(x0 + 2.0, 0.0)]),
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
