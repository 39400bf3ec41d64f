"""ROS bags without ROS, through rosbags (the io extra).

Read `grid_map_msgs/GridMap` and `sensor_msgs/PointCloud2` messages from ROS 1 and ROS 2 bags;
write GridMap and `nav_msgs/OccupancyGrid` messages, and the map server's ``.pgm`` + ``.yaml``.
See docs/ros.md.
"""
