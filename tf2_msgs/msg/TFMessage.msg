# A set of transforms between coordinate frames, as /tf and /tf_static carry them
# (the same definition, and so the same type hash, as ROS 2's tf2_msgs).
geometry_msgs/TransformStamped[] transforms
