"""Recorded runs: writing rosbag2 MCAP bags (:mod:`.writer`) and reading them into numpy
arrays (:mod:`.reader`). No rclpy here."""
