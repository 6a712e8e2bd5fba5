# safetykit robot spec: an AMR in a cross-dock with people and pallets (docs/sites.md).
#
# The same class of robot as warehouse_amr (the MiR100's 0.89 x 0.58 m outline, two
# 270-degree safety laser scanners on opposite corners, four ultrasonic sensors) on a
# different floor: a 24 x 16 m cross-dock hall with four loading docks along its north wall,
# a staging area in front of them, a partition wall with one 2.4 m doorway, and a picking
# area of two rack rows with a 3 m aisle between them and a picker's gap in the south row.
# Pickers walk the aisles, one steps out of the picker's gap into the robot's lane, and a
# pallet put down on the route stands there for a while. The floor plan is a ROS map_server
# map (maps/crossdock_map.yaml / .pgm, written by scripts/crossdock_map.py).
#
# Sources and choices, abbreviated in the comments:
#   [MiR]    the MiR100's published outline (890 x 580 mm) and speeds (1.5 m/s top speed)
#   [S3]     a typical 270-degree safety laser scanner: 40 ms scan, about 80 ms response
#            time, protective fields switched with speed
#   [EUR]    the EUR pallet (EN 13698-1): 1200 x 800 mm
#   [SITES]  docs/sites.md (maps, polygons, footprints, braking, stations)
#   [SIM]    docs/simulator.md (path following, moving obstacles)
#   [choice] an engineering choice made for this example, with the reason next to it
schema: safetykit.robot/1
name: Cross-dock AMR
description: >-
  A 0.89 x 0.58 m differential-drive AMR with two 270-degree safety scanners and four
  ultrasonic sensors in a 24 x 16 m cross-dock: loading docks, a staging area, a doorway and a
  3 m picking aisle, with pickers who walk the aisles and step out of a rack gap, and a
  pallet that stands on the route for a while.

body:
  footprint: {kind: rectangle, length: 0.89, width: 0.58}  # [MiR]; radius defaults to the
                         #   circumscribed 0.531 m (the disc it sweeps turning in place)
  drive: differential
  wheel_radius: 0.1      # [choice] 0.2 m drive wheels
  axle_track: 0.45       # [choice] drive wheels 0.45 m apart, at the body centre
  max_speed: 1.5         # [MiR] top speed
  cruise_speed: 0.8      # [choice] the hall's speed limit for vehicles among pickers
  reaction_time: 0.12    # s [S3] 80 ms scanner response + one 40 ms control cycle
  max_deceleration: 1.0  # m/s^2 [choice] a braking a loaded AMR keeps its load through

duty_cycle: 0.04         # s [S3] one scan per control cycle

zones:
  red: 0.05              # [choice] 5 cm from the outline counts as a collision
  yellow: 0.6            # [choice] the largest protective field, from the outline
  # Braking at cruise: 0.8 * 0.12 + 0.8^2 / (2 * 1.0) = 0.416 m, + 0.1 m margin = 0.516 m,
  # inside the 0.55 m yellow band, so validate does not warn.
  protective_field: {kind: speed_dependent, margin: 0.1}

# Sensor poses in the robot frame (x forward, y left, m), headings in deg (0 = forward).
# Fusion weights [choice]: 0.4 per scanner, 0.05 per ultrasonic sensor (sum 1).
# The scanners sit on the front-left and rear-right corners, each facing out diagonally, so
# their 270-degree fields overlap front-right and rear-left and together see all round [S3].
# 55 beams over 270 degrees (5 degrees) [choice: coarser than a real scanner's 0.5 degrees,
# for the simulator's cost; 9 beams across a 0.6 m person at the 0.6 m yellow zone's 2 m].
# Field sets [choice], the same for both scanners in the robot frame (the outline is
# x +-0.445, y +-0.29): 0.05 m beside the body in every case (the planner's inflation keeps
# racks out of it); ahead of the front, the stopping distance v t_r + v^2 / (2 a) at the top
# of each case plus r_R and a margin: 1.45 m at and above 0.85 m/s (1.405 m at 1.5 m/s),
# 0.6 m below 0.85 m/s (0.51 m), 0.25 m below 0.35 m/s (0.15 m), and 0.15 m at standstill,
# ahead and behind: r_R plus the overshoot of a robot that restarts at walking pace behind a
# standing obstacle (about 0.03 m before its stop acts), so that behind a pallet it stops out
# of its red zone ([SIM], "parked").
# 0.15 m behind in every case (the back-off before a replanned route). The warning fields
# reach 0.15-1.05 m farther ahead and 0.2 m wider.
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
    error: {sigma: 0.02}   # [S3] 1-sigma statistical range error of the class, about 20 mm
    field_set:
      frame: robot
      protective: [[-0.595, -0.34], [1.895, -0.34], [1.895, 0.34], [-0.595, 0.34]]
      warning: [[-0.745, -0.49], [2.945, -0.49], [2.945, 0.49], [-0.745, 0.49]]
      cases:
        - below_speed: 0.05
          protective: [[-0.595, -0.34], [0.595, -0.34], [0.595, 0.34], [-0.595, 0.34]]
          warning: [[-0.745, -0.49], [0.745, -0.49], [0.745, 0.49], [-0.745, 0.49]]
        - below_speed: 0.35
          protective: [[-0.595, -0.34], [0.695, -0.34], [0.695, 0.34], [-0.595, 0.34]]
          warning: [[-0.745, -0.49], [1.295, -0.49], [1.295, 0.49], [-0.745, 0.49]]
        - below_speed: 0.85
          protective: [[-0.595, -0.34], [1.045, -0.34], [1.045, 0.34], [-0.595, 0.34]]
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
    error: {sigma: 0.02}   # [S3] as scanner_fl
    field_set:
      frame: robot
      protective: [[-0.595, -0.34], [1.895, -0.34], [1.895, 0.34], [-0.595, 0.34]]
      warning: [[-0.745, -0.49], [2.945, -0.49], [2.945, 0.49], [-0.745, 0.49]]
      cases:
        - below_speed: 0.05
          protective: [[-0.595, -0.34], [0.595, -0.34], [0.595, 0.34], [-0.595, 0.34]]
          warning: [[-0.745, -0.49], [0.745, -0.49], [0.745, 0.49], [-0.745, 0.49]]
        - below_speed: 0.35
          protective: [[-0.595, -0.34], [0.695, -0.34], [0.695, 0.34], [-0.595, 0.34]]
          warning: [[-0.745, -0.49], [1.295, -0.49], [1.295, 0.49], [-0.745, 0.49]]
        - below_speed: 0.85
          protective: [[-0.595, -0.34], [1.045, -0.34], [1.045, 0.34], [-0.595, 0.34]]
          warning: [[-0.745, -0.49], [1.845, -0.49], [1.845, 0.49], [-0.745, 0.49]]
  # [choice] two ultrasonic sensors at the front and two at the rear for glass and low loads
  # the scanners' plane misses (a pallet's empty deck), 30-degree cones of 3 beams, 2 m range,
  # 30 mm error; no field set: they are not part of the safety function.
  - {name: us_front_l, kind: sonar, x: 0.445, y: 0.145, heading_deg: 0, range: 2.0,
     fov_deg: 30, rays: 3, weight: 0.05, error: {sigma: 0.03}}
  - {name: us_front_r, kind: sonar, x: 0.445, y: -0.145, heading_deg: 0, range: 2.0,
     fov_deg: 30, rays: 3, weight: 0.05, error: {sigma: 0.03}}
  - {name: us_rear_l, kind: sonar, x: -0.445, y: 0.145, heading_deg: 180, range: 2.0,
     fov_deg: 30, rays: 3, weight: 0.05, error: {sigma: 0.03}}
  - {name: us_rear_r, kind: sonar, x: -0.445, y: -0.145, heading_deg: 180, range: 2.0,
     fov_deg: 30, rays: 3, weight: 0.05, error: {sigma: 0.03}}

controller:
  # [SIM] a route planned on the map, tracked by pure pursuit at cruise speed; the scanners'
  # field sets stop the robot on a protective field and slow it to 0.3 m/s on a warning field
  # [choice: walking pace beside people]; after 10 s without progress the route is replanned
  # around what the robot sees [choice: people and pallets in a cross-dock usually clear the
  # way within seconds, and a replan is a detour; twice warehouse_amr's 5 s, which also halves
  # the planning cost of the assessment while the robot waits behind the pallet].
  kind: path_follow
  perception: nearest
  addons: [protective_stop, warning_slow, field_switching, replan]
  tracking: {lookahead: 1.0, warning_speed: 0.3, blocked_wait: 10.0}

environment:
  map: maps/crossdock_map.yaml  # [SITES] relative to this file; the arena is the map's 24 x 16 m
  polygons:
    # [choice] what the floor plan does not show: the painted escape route in front of the
    # fire door on the west wall of the staging area: routes must keep out, sensors see nothing.
    - name: fire_exit
      kind: keep_out
      points: [[0.2, 11.0], [1.2, 11.0], [1.2, 13.0], [0.2, 13.0]]
  stations:
    # Centre lines (scripts/crossdock_map.py): south lane y = 1.4, picking aisle y = 5.1,
    # north lane y = 8.7 (under the partition), the doorway x = 12; the open ends of the
    # picking area x < 4 and x > 20; dock positions 1.2 m in front of the dock bumpers.
    sl_west: [2.0, 1.4]
    sl_east: [22.0, 1.4]
    a_west: [2.0, 5.1]
    a_east: [22.0, 5.1]
    pick_a: [9.0, 5.1]
    nl_west: [2.0, 8.7]
    nl_east: [22.0, 8.7]
    door_s: [12.0, 8.7]
    door_n: [12.0, 11.2]
    dock_2: [10.5, 13.6]
    dock_3: [15.5, 13.6]
  obstacles:
    # [choice] unknown pallets left on the floor: 2 boxes of 0.8 m ([EUR] the short side)
    # placed on the map's free space, each kept the footprint's half-width + r_R off the
    # route legs ([SIM], "World").
    count: 2
    shape: box
    side: 0.8
  moving_obstacles:
    # [choice] people and a pallet on every mission ([SIM], "Moving obstacles"):
    # - two pickers (0.3 m discs, 1 m/s, a brisk walk) walking between random points of the
    #   hall along the aisles, 10 s at each. They do not give way to the robot (the motion
    #   model has no avoidance): walking across its path or into its side, they are the
    #   collisions of missions 1 and 2 (docs/sites.md, "The cross-dock example");
    # - a picker stepping out of the picker's gap in rack row A into the south lane at x = 12 m
    #   after 11 s, about 2 s before the robot gets there at cruise speed on mission 0 (the one
    #   the sensitivity designs drive), walking on across the lane: the hazard a protective
    #   field exists for. The rack hides the picker until they are in the lane; stepping out
    #   as the robot gets there (13 s) they are hit at cruise speed in every episode, which
    #   no field can prevent;
    # - a pallet ([EUR] 1.2 x 0.8 m, the disc of half its diagonal, 0.72 m) put down on the
    #   route at 60 % of it from the start and taken away after 25 s: the robot stops before it
    #   and waits (on mission 0 about 7 s), then drives on.
    - {kind: person, count: 2, radius: 0.3, speed: 1.0,
       motion: {kind: aisle_walk, pause: 10.0}}
    - {kind: person, radius: 0.3, speed: 1.0,
       motion: {kind: step_out, at: [12.0, 1.4], time: 11.0, angle_deg: -90, depth: 1.5,
                stop: false}}
    - {kind: pallet, radius: 0.72,
       motion: {kind: parked, at: 0.6, offset: 0.0, time: 0.0, duration: 25.0}}

missions:
  # [choice] three runs; the shortest first (the sensitivity designs and fault campaigns drive
  # mission 0): replenishment along the south lane past the picker's gap and up to the
  # aisle's east end; inbound from dock 2 through the doorway, along the north lane and into
  # the picking aisle; outbound from the aisle, up the west end and through the doorway to
  # dock 3.
  - route: [sl_west, sl_east, a_east]
  - route: [dock_2, door_n, door_s, nl_east, a_east, pick_a]
  - route: [pick_a, a_west, nl_west, door_s, door_n, dock_3]

simulation:
  episodes: 80           # [choice] the default assessment's cost kept at about
                         #   warehouse_amr's (docs/sites.md, "The cross-dock example"): its
                         #   episodes cost about 1.7 times as much (people, the pallet, waits)
  max_time_factor: 4.0   # [choice] timeout 4 d / v: room to wait behind the pallet and people

sensitivity:
  sigma_bounds: [0.0, 0.3]  # m [choice] up to about half the yellow band
  samples: 256

acceptance:
  - {metric: collisions_per_km, max: 0.5, confidence: 0.95}
  - {metric: p_miss, max: 0.01}
  - {metric: success_rate, min: 0.95, confidence: 0.95}
