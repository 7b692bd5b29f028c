"""Plumbing shared by the cpg walker packages: the parameter schema, exit codes, params files, stamps, the fast CDR path, realtime settings; ROS-side helpers in cpgwalk_common.ros."""
