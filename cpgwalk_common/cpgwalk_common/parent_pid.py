"""The environment variable that carries the PID of the process that started a node.

`cpgwalk run` (``walker_sim.cli.run.plan``, no ROS) sets it for its children; each node
reads it at start-up and asks to die with that process (``cpgwalk_common.ros.node_main``).
"""

PARENT_PID_ENV = 'CPGWALK_PARENT_PID'
