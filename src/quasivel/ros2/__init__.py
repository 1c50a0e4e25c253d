"""quasivel on ROS 2: the frames, the controller and simulator nodes, rosbag2 in and out.

The frame conversions (:mod:`quasivel.ros2.frames`), the controller's tick
(:mod:`quasivel.ros2.law_loop`) and the bags (:mod:`quasivel.ros2.bag`, with ``rosbags``) need
no ROS; the nodes (:mod:`quasivel.ros2.controller`, :mod:`quasivel.ros2.simulator`) import
``rclpy``, which ``pip install quasivel[ros2]`` brings (docs/ros2.md).
"""
