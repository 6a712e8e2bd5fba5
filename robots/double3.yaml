# safetykit robot spec: Double Robotics Double 3, a self-balancing two-wheeled telepresence
# robot, in an office.
#
# The paper used a physical Double 3 in its lab for perfect sensing only (Fig. 4c) and gives
# no numbers for it, so this file rests on public material and on stated estimates.
# Sources used below, abbreviated in the comments:
#   [sdk]    Double Robotics' developer SDK, github.com/doublerobotics/d3-sdk: README.md
#            ("RealSense D430 depth sensors", plural; Nvidia Jetson TX2 head) and docs/API.md
#            (two depth streams, depth.front and depth.floor, each with an 848 x 480 region of
#            interest; an ultrasonic cycle over sensor indices 0-4, i.e. five sensors, the
#            centre one facing people at the screen; navigate.drive to be re-sent every 200 ms)
#   [specs]  Double 3 tech specs page, doublerobotics.com/tech-specs.html (linked from [sdk]).
#            We could not read it while writing this file; values said to come from it are
#            from memory and are marked ESTIMATE.
#   [intel]  Intel RealSense D400-series datasheet: the D430 is the depth module of the D435,
#            depth field of view about 87 deg x 58 deg, best depth quality up to about 3 m,
#            depth RMS error below 2 % at 2 m (a stereo camera's error grows with the square
#            of the distance)
#   [SENS]   docs/sensors.md (measurement models, fault modes, controller add-ons)
#   [press]  Vice (2016) and IEEE Spectrum on the older Double 2: "power drive" of 1.6 mph
#            (0.72 m/s), 80 % faster than its normal drive (about 0.4 m/s)
#   [MODEL]  docs/model.md (validity domain)
#   [SIM]    docs/simulator.md
#   [choice] an engineering choice made for this spec, with the reason next to it
# ESTIMATE marks a number that is not taken from a published source; replace it with a
# measured value before relying on the assessment.
schema: safetykit.robot/1
name: Double 3
description: >-
  Double Robotics Double 3 telepresence robot (self-balancing, two wheels) with its two Intel
  RealSense D430 depth sensors (front and floor) and five ultrasonic rangers, in an office
  room with chairs and bins; nominal depth and ultrasonic noise (the paper's Fig. 4c assumed
  perfect sensing).

body:
  radius: 0.2            # m, ESTIMATE: a disc enclosing the wheel base, with some margin for the
                         #   parking kickstands; [specs] gives no footprint we could confirm
  drive: differential    # [sdk/specs] two wheels, self-balancing like a Segway: it steers by
                         #   wheel-speed difference. The balancing dynamics are not modelled.
  wheel_radius: 0.08     # m, ESTIMATE (not published as far as we know)
  axle_track: 0.25       # m, ESTIMATE (not published as far as we know)
  max_speed: 0.5         # m/s, ESTIMATE: our recollection of [specs], not verified. [press]
                         #   reports 0.72 m/s for the Double 2's power drive, so the real top
                         #   speed may be higher; check before use.
  cruise_speed: 0.35     # m/s, ESTIMATE [choice]: a walking-pace cruise below the top speed,
                         #   in line with the Double 2's normal drive of about 0.4 m/s [press]

duty_cycle: 0.1          # s, ESTIMATE [choice]: the avoidance loop rate is not published. The
                         #   depth sensors stream at tens of frames per second [intel] and the
                         #   SDK's drive command is refreshed every 200 ms [sdk]; 10 Hz lies
                         #   between the two.

zones:
  red: 0.15              # m [choice]: an obstacle within 15 cm of the base counts as a
                         #   collision; people and furniture in an office must not be brushed
  yellow: 0.5            # m [choice]: avoidance starts half a metre out, about 1.4 s of
                         #   travel at the 0.35 m/s cruise -> yellow band b_Y = 0.35 m

# Mounting: the depth sensors and ultrasonic rangers sit in the head, above the base centre;
# in the 2D model they are placed at x = 0.05 m (slightly forward), y = 0 [ESTIMATE]. A 2D
# model cannot capture that head-height ultrasonic sensors may miss low obstacles.
# Weights: [choice] the two depth sensors carry most of the fused proximity reading (0.35 each)
# and the five ultrasonic rangers share the rest (0.06 each); the sum is exactly 1.00.
# Responses: the D430's depth noise grows with the square of the range, below 2 % at 2 m
#   [intel]: sigma(d) = c d^2 with c = 0.01 per metre (4 cm at 2 m, the datasheet's bound, so
#   conservative). The ultrasonic rangers: 1 % of the range plus 3 mm, typical of small
#   ultrasonic rangers [ESTIMATE]. The paper's Fig. 4c assumed perfect sensing; set the
#   responses to {kind: range} to reproduce it.
# Errors: sigma 0, bias 0: no error beyond the responses' noise [choice].
# No steering weights: for depth cameras the simulator steers with a Gaussian weighting over
# the beams [SIM]; the ultrasonic rangers only contribute to the zone decision and fusion.
sensors:
  - name: depth_front
    kind: depth_camera
    x: 0.05
    y: 0.0
    heading_deg: 0.0     # [sdk] depth.front looks ahead
    range: 3.0           # m [intel] best-quality depth up to about 3 m (the D430 reports further,
                         #   with error growing with the square of the distance)
    fov_deg: 87.0        # [intel] D430 depth horizontal field of view about 87 deg
    rays: 32             # [choice] one image row sampled by 32 rays (2.7 deg apart); a 0.5 m
                         #   bin at 3 m spans 9.5 deg, i.e. 3 or more rays
    weight: 0.35
    response: {kind: range_proportional, a: 0.0, b: 0.0, c: 0.01}
    error: {sigma: 0.0, bias: 0.0}
  - name: depth_floor
    kind: depth_camera
    x: 0.05
    y: 0.0
    heading_deg: 0.0     # [sdk] depth.floor looks forward and down at the floor ahead
    range: 1.5           # m, ESTIMATE: tilted down from the head, its view meets the floor
                         #   about 1-2 m ahead, so it sees low obstacles only that far out
    fov_deg: 87.0        # [intel] same D430 module as the front sensor
    rays: 32             # [choice] as for depth_front
    weight: 0.35
    response: {kind: range_proportional, a: 0.0, b: 0.0, c: 0.01}
    error: {sigma: 0.0, bias: 0.0}
  # Five ultrasonic rangers [sdk: indices 0-4, index 2 the centre one]. Headings, range and
  # beam width are ESTIMATES: a fan over the front at 30 deg steps, 2.5 m range and a 25 deg
  # beam (typical of small ultrasonic rangers), each beam drawn as 5 rays.
  - name: us0
    kind: sonar
    x: 0.05
    y: 0.0
    heading_deg: 60.0
    range: 2.5
    fov_deg: 25.0
    rays: 5
    weight: 0.06
    response: {kind: range_proportional, a: 0.003, b: 0.01, c: 0.0}
    error: {sigma: 0.0, bias: 0.0}
  - name: us1
    kind: sonar
    x: 0.05
    y: 0.0
    heading_deg: 30.0
    range: 2.5
    fov_deg: 25.0
    rays: 5
    weight: 0.06
    response: {kind: range_proportional, a: 0.003, b: 0.01, c: 0.0}
    error: {sigma: 0.0, bias: 0.0}
  - name: us2
    kind: sonar
    x: 0.05
    y: 0.0
    heading_deg: 0.0     # [sdk] the centre sensor
    range: 2.5
    fov_deg: 25.0
    rays: 5
    weight: 0.06
    response: {kind: range_proportional, a: 0.003, b: 0.01, c: 0.0}
    error: {sigma: 0.0, bias: 0.0}
  - name: us3
    kind: sonar
    x: 0.05
    y: 0.0
    heading_deg: -30.0
    range: 2.5
    fov_deg: 25.0
    rays: 5
    weight: 0.06
    response: {kind: range_proportional, a: 0.003, b: 0.01, c: 0.0}
    error: {sigma: 0.0, bias: 0.0}
  - name: us4
    kind: sonar
    x: 0.05
    y: 0.0
    heading_deg: -60.0
    range: 2.5
    fov_deg: 25.0
    rays: 5
    weight: 0.06
    response: {kind: range_proportional, a: 0.003, b: 0.01, c: 0.0}
    error: {sigma: 0.0, bias: 0.0}
# Every range (1.5 m or more) exceeds the 0.5 m yellow zone plus the 0.2 m body radius.

controller:
  # Stated explicitly [SENS]: Algorithm 1 decides the zone from the nearest reading; the yellow
  # zone steers with a Gaussian weighting over the beams [SIM]. Every add-on beyond Algorithm 1
  # is on [choice: the controller the built-in robots were tuned with]; the report's ablation
  # shows which result depends on which add-on. addons: [] is the paper's Algorithm 1 exactly.
  perception: nearest
  addons: [memory, speed_cap, turn_commit, progress_escape]

fusion:
  correlation: independent  # [choice] no data on shared error between these sensors; a
                            #   circulant or full matrix can be set here when measured
  repair: none
  injection: cholesky

environment:
  # [choice] an office room: 10 m x 10 m with 12 round obstacles of 0.5 m (chairs, bins,
  # plant pots); the paper's lab layout is not published.
  arena: {width: 10.0, height: 10.0}
  obstacles:
    count: 12            # [choice] -> mu_O = 12 / 100 = 0.12 per m^2
    shape: cylinder      # [choice] chairs and bins are roughly round in plan
    diameter: 0.5        # m [choice] -> mu_R = 0.25 m
    size_spread: 0.3     # [choice] office furniture varies in size (+-30 % around 0.5 m)
    clustering_k: null   # [choice] Poisson placement; furniture clusters in reality, try k = 2
  # Model validity domain for this default environment ([MODEL]):
  #   R = mu_R + r_Y = 0.25 + 0.5 = 0.75 m
  #   1 - pi mu_O R^2 = 1 - pi * 0.12 * 0.75^2 = 0.788 > 0  (perfect-sensing time overhead
  #   1/0.788 - 1 = 0.27)
  #   per-cycle encounter p = pi v tau R mu_O = pi * 0.35 * 0.1 * 0.75 * 0.12 = 0.0099 <= 1
  # Room to route: the obstacles cover 12 * 0.196 = 2.4 m^2 (2.4 % of the floor); passing
  # between two without a yellow-zone entry needs 2 * (0.2 + 0.5) = 1.4 m, and the mean
  # nearest-neighbour centre distance is 0.5 / sqrt(0.12) = 1.44 m, so some pairs are routed
  # around rather than between.

missions:
  # The simulator keeps start and goal 0.2 + 0.5 + 0.3 = 1.0 m from the walls, leaving an
  # 8 m x 8 m square (diagonal 11.3 m) [choice of missions below].
  - length: 8.0          # m: a walk across the room; R/d = 0.094, inside the R << d guidance
  # A patrol around the room, 1.5 m from every wall (more than the 1.0 m margin); length
  # 3 x 7 m = 21 m.
  - waypoints: [[1.5, 1.5], [8.5, 1.5], [8.5, 8.5], [1.5, 8.5]]

model:
  variant: corrected     # [MODEL] the default variant (errata fixed)

simulation:
  episodes: 2000         # [choice] zero collisions in 2000 x 8 m = 16 km bounds the rate at
                         #   about 0.19/km (95 %)
  max_time_factor: 5.0   # [choice, CONTRACTS default] timeout = 5 d / v

sensitivity:
  sigma_bounds: [0.0, 0.3]   # m [choice]: up to nearly the 0.35 m yellow band; about the error
                             #   of a D430 near its 3 m range and of a sonar at a glancing angle
  extra_factors:
    # [choice] half to double the default clutter; at 24 obstacles
    # 1 - pi mu_O R^2 = 1 - pi * 0.24 * 0.5625 = 0.58, still inside the validity domain
    - {path: environment.obstacles.count, bounds: [6, 24]}
  samples: 2048          # [choice] Sobol base sample (power of 2); 7 sensors + 1 extra factor

acceptance:
  # [choice] pre-deployment criteria for a robot that drives among people. With the default
  # perfect sensing the model gives p_miss = 0, zero collisions and a time overhead of 0.27,
  # so the model criteria pass.
  - {metric: collisions_per_km, max: 0.5, confidence: 0.95}  # at most one red-zone entry per 2 km
  - {metric: time_overhead, max: 0.5}     # E[T] / (d/v) - 1; model 0.27 at perfect sensing
  - {metric: p_miss, max: 0.01}           # at most 1 % of yellow-band obstacles missed
  - {metric: success_rate, min: 0.95, confidence: 0.95}
