# safetykit robot spec: a warehouse AMR on a floor plan (docs/sites.md).
#
# An autonomous mobile robot of the common 0.89 x 0.58 m class (the MiR100's outline) with
# two 270-degree safety laser scanners on opposite corners and four ultrasonic sensors,
# driving pick runs along the aisles of a 30 x 20 m warehouse. The floor plan is a ROS
# map_server map (maps/warehouse_map.yaml / .pgm, written by scripts/warehouse_map.py); the routes
# are given as named stations on it.
#
# Sources and choices, abbreviated in the comments:
#   [MiR]    the MiR100's published outline (890 x 580 mm) and speeds (1.5 m/s top speed)
#   [S3]     a typical 270-degree safety laser scanner: 40 ms scan, about 80 ms response
#            time, protective fields switched with speed
#   [SITES]  docs/sites.md (maps, polygons, footprints, braking, stations)
#   [choice] an engineering choice made for this example, with the reason next to it
#
# The simulator drives the rectangle on the map (docs/sites.md "What the simulator supports"):
# rays are marched on the map's cells, the clearance is the outline's, the pallets are placed
# on the map's free space off the route legs; the keep-out area is left to validate's route
# checks (the simulator's sensors do not see it).
schema: safetykit.robot/1
name: Warehouse AMR
description: >-
  A 0.89 x 0.58 m differential-drive AMR with two 270-degree safety scanners (front-left and
  rear-right corners) and four ultrasonic sensors, on pick runs along the aisles of a
  30 x 20 m warehouse floor plan with racks, an unmapped office and a keep-out area.

body:
  footprint: {kind: rectangle, length: 0.89, width: 0.58}  # [MiR]; radius defaults to the
                         #   circumscribed 0.531 m (the disc it sweeps turning in place)
  drive: differential
  wheel_radius: 0.1      # [choice] 0.2 m drive wheels
  axle_track: 0.45       # [choice] drive wheels 0.45 m apart, at the body centre
  max_speed: 1.5         # [MiR] top speed
  cruise_speed: 0.8      # [choice] aisle speed, well below the top speed with people around
  reaction_time: 0.12    # s [S3] 80 ms scanner response + one 40 ms control cycle
  max_deceleration: 1.0  # m/s^2 [choice] a braking a loaded AMR keeps its load through

duty_cycle: 0.04         # s [S3] one scan per control cycle

zones:
  red: 0.05              # [choice] 5 cm from the outline counts as a collision
  yellow: 0.6            # [choice] the largest protective field, from the outline
  # Braking at cruise: 0.8 * 0.12 + 0.8^2 / (2 * 1.0) = 0.416 m, + 0.1 m margin = 0.516 m,
  # inside the 0.55 m yellow band, so validate does not warn. At lower speeds the field
  # shrinks: 0.1 + 0.12 v + v^2 / 2 (0.17 m at 0.3 m/s).
  protective_field: {kind: speed_dependent, margin: 0.1}

# Sensor poses in the robot frame (x forward, y left, m), headings in deg (0 = forward).
# Fusion weights [choice]: 0.4 per scanner, 0.05 per ultrasonic sensor (sum 1).
# The scanners sit on the front-left and rear-right corners, each facing out diagonally, so
# their 270-degree fields overlap front-right and rear-left and together see all round [S3].
# 55 beams over 270 degrees (5 degrees) [choice: coarser than a real scanner's 0.5 degrees,
# for the simulator's cost (rays are most of a step on a map); still 2 beams across a 0.8 m
# pallet at 8 m and 9 at the 0.6 m yellow zone's distance of 2 m]. Four ultrasonic sensors,
# two at the front and two at the rear for glass and low loads the scanners' plane misses,
# 30-degree cones of 3 beams, 2 m range [choice]; the sides are the scanners'.
# Safety fields [S3][choice] (docs/sensors.md, "Safety fields"), the same on both scanners in
# the robot frame (each sees its own 270 degrees of them), switched with the speed. Ahead of
# the body the protective field covers the stopping distance 0.12 v + v^2 / 2 plus a margin:
# 1.45 m at and above 0.85 m/s (1.405 m at the 1.5 m/s top speed), 0.6 m below 0.85 m/s
# (0.56 m), 0.25 m below 0.35 m/s (0.20 m), and at standstill 0.12 m ahead and behind (past
# the 0.05 m red zone); 0.05 m beside the body (the planner keeps 0.1 m more from racks).
# The warning fields reach 0.8-1 m farther ahead and 0.2 m wider: inside them the robot
# slows to 0.3 m/s. The ultrasonic sensors carry no fields: not part of the safety function.
sensors:
  - name: scanner_fl
    kind: lidar
    x: 0.445
    y: 0.29
    heading_deg: 45
    range: 8.0
    fov_deg: 270
    rays: 55
    weight: 0.4
    error: {sigma: 0.02}
    field_set:
      frame: robot
      protective: [[-0.545, -0.34], [1.895, -0.34], [1.895, 0.34], [-0.545, 0.34]]
      warning: [[-0.745, -0.49], [2.945, -0.49], [2.945, 0.49], [-0.745, 0.49]]
      cases:
        - below_speed: 0.05
          protective: [[-0.565, -0.34], [0.565, -0.34], [0.565, 0.34], [-0.565, 0.34]]
          warning: [[-0.745, -0.49], [0.745, -0.49], [0.745, 0.49], [-0.745, 0.49]]
        - below_speed: 0.35
          protective: [[-0.545, -0.34], [0.695, -0.34], [0.695, 0.34], [-0.545, 0.34]]
          warning: [[-0.745, -0.49], [1.295, -0.49], [1.295, 0.49], [-0.745, 0.49]]
        - below_speed: 0.85
          protective: [[-0.545, -0.34], [1.045, -0.34], [1.045, 0.34], [-0.545, 0.34]]
          warning: [[-0.745, -0.49], [1.845, -0.49], [1.845, 0.49], [-0.745, 0.49]]
  - name: scanner_rr
    kind: lidar
    x: -0.445
    y: -0.29
    heading_deg: -135
    range: 8.0
    fov_deg: 270
    rays: 55
    weight: 0.4
    error: {sigma: 0.02}
    field_set:
      frame: robot
      protective: [[-0.545, -0.34], [1.895, -0.34], [1.895, 0.34], [-0.545, 0.34]]
      warning: [[-0.745, -0.49], [2.945, -0.49], [2.945, 0.49], [-0.745, 0.49]]
      cases:
        - below_speed: 0.05
          protective: [[-0.565, -0.34], [0.565, -0.34], [0.565, 0.34], [-0.565, 0.34]]
          warning: [[-0.745, -0.49], [0.745, -0.49], [0.745, 0.49], [-0.745, 0.49]]
        - below_speed: 0.35
          protective: [[-0.545, -0.34], [0.695, -0.34], [0.695, 0.34], [-0.545, 0.34]]
          warning: [[-0.745, -0.49], [1.295, -0.49], [1.295, 0.49], [-0.745, 0.49]]
        - below_speed: 0.85
          protective: [[-0.545, -0.34], [1.045, -0.34], [1.045, 0.34], [-0.545, 0.34]]
          warning: [[-0.745, -0.49], [1.845, -0.49], [1.845, 0.49], [-0.745, 0.49]]
  - {name: us_front_l, kind: sonar, x: 0.445, y: 0.145, heading_deg: 0, range: 2.0,
     fov_deg: 30, rays: 3, weight: 0.05, error: {sigma: 0.03}}
  - {name: us_front_r, kind: sonar, x: 0.445, y: -0.145, heading_deg: 0, range: 2.0,
     fov_deg: 30, rays: 3, weight: 0.05, error: {sigma: 0.03}}
  - {name: us_rear_l, kind: sonar, x: -0.445, y: 0.145, heading_deg: 180, range: 2.0,
     fov_deg: 30, rays: 3, weight: 0.05, error: {sigma: 0.03}}
  - {name: us_rear_r, kind: sonar, x: -0.445, y: -0.145, heading_deg: 180, range: 2.0,
     fov_deg: 30, rays: 3, weight: 0.05, error: {sigma: 0.03}}

controller:
  # [choice] the controller AMRs ship with: a route planned on the map (A* on the map's cells,
  # inflated by the footprint), tracked by pure pursuit at cruise speed; the scanners' field
  # sets (above) stop the robot on a protective field and slow it to 0.3 m/s on a warning
  # field; after 5 s without progress the route is replanned around what the robot sees
  # (docs/simulator.md, "Path following"). The sonars have no field set: they monitor the
  # zones below.
  kind: path_follow
  perception: nearest
  addons: [protective_stop, warning_slow, field_switching, replan]
  tracking: {lookahead: 1.0, warning_speed: 0.3, blocked_wait: 5.0}

environment:
  map: maps/warehouse_map.yaml  # [SITES] relative to this file; the arena is the map's 30 x 20 m
  polygons:
    # [choice] what the floor plan does not show: a building column in the north lane, and
    # the battery-charging bay, painted on the floor: routes must keep out, sensors see nothing.
    - name: column_n
      kind: wall
      points: [[15.0, 18.6], [15.4, 18.6], [15.4, 19.0], [15.0, 19.0]]
    - name: charging_bay
      kind: keep_out
      points: [[26.5, 17.5], [29.8, 17.5], [29.8, 19.8], [26.5, 19.8]]
  stations:
    # Aisle centre lines: south lane y = 1.8, aisles y = 6.1, 10.3, 14.5; the cross aisle
    # between the rack halves is x = 15 (2 m wide).
    dock: [3.0, 1.8]
    south_east: [26.5, 1.8]
    a1_west: [4.0, 6.1]
    a1_cross: [15.0, 6.1]
    a1_east: [26.5, 6.1]
    a2_west: [4.0, 10.3]
    a2_cross: [15.0, 10.3]
    a2_east: [26.5, 10.3]
    a3_west: [4.0, 14.5]
    a3_east: [26.5, 14.5]
  obstacles:
    # [choice] unknown pallets left in the aisles: 4 boxes of 0.8 m (EUR pallet's long side)
    # placed on the map's free space, each kept the footprint's half-width + r_R off the route
    # legs (docs/simulator.md, "Sites and footprints").
    count: 4
    shape: box
    side: 0.8
  moving_obstacles:
    # [choice] two pickers (0.3 m discs, 1 m/s) on every mission (docs/simulator.md, "Moving
    # obstacles"). One walks across the route at 30 % of it after 8 s, a few metres ahead of
    # the robot; on the map it walks only the free stretch of its line (it waits at a rack
    # face, crosses, and stands at the far side). The other steps out of the free space beside
    # the route into the robot's path at half the route, 16.6 s in (as the robot gets there
    # at cruise speed on mission 0, the one the sensitivity designs drive), and walks on
    # across the aisle: the hazard a protective field exists for (the robot must slow or stop
    # and let the person pass; blind, it hits the person at cruise speed).
    - {kind: person, radius: 0.3, speed: 1.0,
       motion: {kind: crossing, at: 0.3, time: 8.0, angle_deg: 90}}
    - {kind: person, radius: 0.3, speed: 1.0,
       motion: {kind: step_out, at: 0.5, time: 16.6, angle_deg: -90, depth: 1.5, stop: false}}

missions:
  # [choice] three pick runs: along the south lane and up the east staging area; from the dock
  # out along aisle 1 and back through the cross aisle and aisle 2; the whole of aisle 3.
  # The shortest first: the sensitivity designs and fault campaigns drive mission 0.
  - route: [dock, south_east, a1_east]
  - route: [dock, a1_west, a1_cross, a2_cross, a2_west, dock]
  - route: [a3_west, a3_east, a2_east, a1_east]

simulation:
  episodes: 240          # [choice] 122 rays per step over 28-39 m missions; 240 episodes
                         #   (6.7 km of the shortest) bound its collision rate at 0.45/km
                         #   (95 %) with none, within the 0.5/km criterion
  max_time_factor: 4.0   # [choice] timeout 4 d / v: room to wait behind pallets

sensitivity:
  sigma_bounds: [0.0, 0.3]  # m [choice] up to about half the yellow band
  samples: 256

acceptance:
  - {metric: collisions_per_km, max: 0.5, confidence: 0.95}
  - {metric: p_miss, max: 0.01}
  - {metric: success_rate, min: 0.95, confidence: 0.95}
  # [choice] no red-zone entry faster than 0.3 m/s: a bump below 0.3 m/s is treated as a
  # non-injurious touch in this example (a choice, not a figure from a standard). Judged per
  # episode: any episode above it fails the row; none passes once the episodes bound the
  # probability of one by p_max, default 1 - confidence = 0.05 (59 episodes; docs/results.md,
  # "Impact speed").
  - {metric: impact_speed_mps, max: 0.3, confidence: 0.95}
