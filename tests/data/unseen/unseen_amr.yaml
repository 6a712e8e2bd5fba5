# safetykit robot spec: warehouse_amr on a warehouse map it has not seen (docs/simulator.md,
# "Route planning"), for the path_follow controller's done-when test.
#
# The body, sensors and zones are robots/warehouse_amr.yaml's (copied, with its sources);
# the sensing is perfect (every sigma 0), there are no random obstacles and no people: what
# is left is the map. The map (unseen_map.yaml / .pgm, written by scripts/unseen_map.py) is a
# 20 x 12 m hall with three racks, two 2.4 m aisles between them (centre lines y = 4.2 and
# 7.8 m) and one wall stub at x = 9.8-10.2 m standing 0.6 m into the first aisle: on the
# aisle's centre line the 0.58 m wide robot passes it with 0.31 m between its side and the
# stub, less than the 0.55 m yellow band. Both missions drive the first aisle past the stub.
# `controller` is the reactive one for now; the path-following test sets `kind: path_follow`.
schema: safetykit.robot/1
name: Warehouse AMR on an unseen map
description: >-
  warehouse_amr's 0.89 x 0.58 m AMR with perfect sensing on an unseen 20 x 12 m warehouse map:
  three racks, 2.4 m aisles and a wall stub 0.31 m beside the robot's side on its route.

body:
  footprint: {kind: rectangle, length: 0.89, width: 0.58}
  drive: differential
  wheel_radius: 0.1
  axle_track: 0.45
  max_speed: 1.5
  cruise_speed: 0.8
  reaction_time: 0.12
  max_deceleration: 1.0

duty_cycle: 0.04

zones:
  red: 0.05
  yellow: 0.6
  protective_field: {kind: speed_dependent, margin: 0.1}

# warehouse_amr's scanners and ultrasonic sensors, every error 0 (perfect sensing).
sensors:
  - {name: scanner_fl, kind: lidar, x: 0.445, y: 0.29, heading_deg: 45, range: 8.0,
     fov_deg: 270, rays: 55, weight: 0.4, error: {sigma: 0.0}}
  - {name: scanner_rr, kind: lidar, x: -0.445, y: -0.29, heading_deg: -135, range: 8.0,
     fov_deg: 270, rays: 55, weight: 0.4, error: {sigma: 0.0}}
  - {name: us_front_l, kind: sonar, x: 0.445, y: 0.145, heading_deg: 0, range: 2.0,
     fov_deg: 30, rays: 3, weight: 0.05, error: {sigma: 0.0}}
  - {name: us_front_r, kind: sonar, x: 0.445, y: -0.145, heading_deg: 0, range: 2.0,
     fov_deg: 30, rays: 3, weight: 0.05, error: {sigma: 0.0}}
  - {name: us_rear_l, kind: sonar, x: -0.445, y: 0.145, heading_deg: 180, range: 2.0,
     fov_deg: 30, rays: 3, weight: 0.05, error: {sigma: 0.0}}
  - {name: us_rear_r, kind: sonar, x: -0.445, y: -0.145, heading_deg: 180, range: 2.0,
     fov_deg: 30, rays: 3, weight: 0.05, error: {sigma: 0.0}}

controller: {perception: nearest}

environment:
  map: unseen_map.yaml  # relative to this file; the arena is the map's 20 x 12 m
  stations:
    # Aisle ends in the staging areas (x 0.2-4 and 16-19.8 m), on the aisles' centre lines.
    aisle1_west: [2.0, 4.2]
    aisle1_east: [18.0, 4.2]
    aisle2_west: [2.0, 7.8]
    aisle2_east: [18.0, 7.8]
  obstacles: {count: 0, shape: box, side: 0.8}

missions:
  # Along the first aisle past the stub; and back past it, up the west staging area and
  # along the second aisle.
  - route: [aisle1_west, aisle1_east]
  - route: [aisle1_east, aisle1_west, aisle2_west, aisle2_east]

simulation:
  episodes: 40
  max_time_factor: 4.0
