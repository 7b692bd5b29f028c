"""A free ROS domain on this host, found by probing (ROS layer; rclpy is imported by the
probe itself, so that importing this module needs no ROS): what `cpgwalk run` takes when
``$ROS_DOMAIN_ID`` is unset, and what the realtime benchmark runs its graphs on."""

import os
import random
import time


def free_domain(tries: int = 8) -> int:
    """A ROS domain with no participants visible on this host (probed for 0.4 s each)."""
    import rclpy
    cands = random.Random(os.getpid() ^ int(time.time())).sample(range(1, 102), tries)
    for d in cands:
        ctx = rclpy.Context()
        rclpy.init(context=ctx, domain_id=d)
        try:
            node = rclpy.create_node('cpgwalk_probe', context=ctx)
            t0 = time.monotonic()
            busy = False
            while time.monotonic() - t0 < 0.4 and not busy:
                time.sleep(0.05)
                busy = any(n != 'cpgwalk_probe' for n, _ in
                           node.get_node_names_and_namespaces())
            node.destroy_node()
        finally:
            rclpy.shutdown(context=ctx)
        if not busy:
            return d
    raise RuntimeError('no free ROS domain found among %s; set ROS_DOMAIN_ID' % cands)
