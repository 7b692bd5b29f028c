"""The workspace's one codec for ROS 2 messages as bytes, pure Python (no rclpy): ``cdr``
(the wire format: the loop's messages at fixed layouts, any message's layout for the bag
tools) and ``msgdef`` (the ``.msg`` grammar and the concatenated definitions bags store)."""
