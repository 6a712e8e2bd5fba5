# ROS map_server map of an unseen warehouse for the path_follow test (scripts/unseen_map.py).
image: unseen_map.pgm
resolution: 0.05
origin: [0.0, 0.0, 0.0]
negate: 0
occupied_thresh: 0.65
free_thresh: 0.196
mode: trinary
