# safetykit robot spec: Adept MobileRobots Pioneer 3-AT with a Sick LMS 291 laser scanner, as
# simulated in Webots for the paper's experiments.
#
# Sources used below, abbreviated in the comments:
#   [T1]     the paper (Biswas, Paul, Bagchi), Table I
#   [SecIV]  the paper, Sec. IV (experiment I, Fig. 4a; Exp. II "similar trend" for the 3-AT)
#   [proto]  Webots projects/robots/adept/pioneer3/protos/Pioneer3at.proto (values as
#            collected in docs/robots.md)
#   [sick]   Webots projects/devices/sick/protos/SickLms291.proto (docs/robots.md)
#   [MODEL]  docs/model.md (erratum E12, validity domain)
#   [SIM]    docs/simulator.md
#   [SENS]   docs/sensors.md (measurement models, fault modes, controller add-ons)
#   [LMS]    SICK LMS 200/211/221/291 Laser Measurement Systems, Technical Description,
#            technical data: resolution 10 mm, statistical error (1 sigma) typically 10 mm
#            (as quoted there for the mm mode at short range; check the revision for the
#            unit in use)
#   [choice] an engineering choice made for this spec, with the reason next to it
schema: safetykit.robot/1
name: Pioneer 3-AT
description: >-
  Pioneer 3-AT (Webots model), four-wheel skid steer, with a forward 180-degree Sick LMS 291
  lidar; the paper's Exp. I setup (20 boxes of 0.6 m in 25 m x 25 m); nominal lidar noise and
  resolution from the SICK datasheet.

body:
  # [proto] footprint 0.508 m x 0.497 m. Modelled as the circumscribed disc [choice]:
  # sqrt(0.254^2 + 0.2485^2) = 0.355 m, so the disc contains the whole footprint and reported
  # clearances are never optimistic.
  radius: 0.355
  # [proto] the 3-AT is a four-wheel skid-steer platform. The spec knows only differential and
  # holonomic drives; skid steer is modelled as a differential drive on the 0.394 m track
  # [choice]. This ignores wheel slip, which in reality makes turning slower than the ideal
  # differential model predicts.
  drive: differential
  wheel_radius: 0.11     # [proto/robots.md] about 0.11 m
  axle_track: 0.394      # [proto] track 0.394 m (wheelbase 0.266 m is not used by the model)
  max_speed: 0.7         # [T1] 0.7 m/s (= [proto] 6.4 rad/s x 0.11 m)
  cruise_speed: 0.46     # [T1] average velocity 0.46 m/s. (The Webots sample controller
                         #   cruises at 5 rad/s x 0.11 m = 0.55 m/s.)

duty_cycle: 0.032        # s. The paper does not state tau; 32 ms is Webots' default
                         #   WorldInfo.basicTimeStep [choice: assumed for the paper's worlds].

zones:
  red: 1.0               # [T1] r_R = 1.0 m
  yellow: 1.5            # [T1] r_Y = 1.5 m  -> yellow band b_Y = 0.5 m

sensors:
  - name: lms291
    kind: lidar
    x: 0.136             # [sick/robots.md] mounted 0.136 m forward of the centre
    y: 0.0               # on the centre line
    heading_deg: 0.0     # scans the forward half plane
    range: 80.0          # [T1] and [sick] 80 m (minimum range 0.01 m is not a spec field)
    fov_deg: 180.0       # [T1] and [sick] 180 deg
    # [choice] 91 rays (2 deg apart) instead of the 180 beams of [sick]: ray casting dominates
    # the simulator's cost and 180 rays is 20 times the Khepera's 9. 91 rays keep every
    # relevant obstacle visible: a 0.6 m box at the 4 m reaction distance of the Webots sample
    # controller spans 8.6 deg (4 rays), at the 1.5 m yellow zone about 22 deg (11 rays).
    # Set rays: 180 for a like-for-like comparison with Webots.
    rays: 91
    weight: 1.0          # the only sensor carries all the fusion weight
    # no steering: for lidars the simulator steers with a Gaussian weighting over the beams
    # [SIM], as the Webots sample controller does (sigma = 36 of 180 beams).
    # response: statistical error 10 mm (1 sigma) per beam and scan, readings in steps of
    #   10 mm [LMS]; the error does not grow with range over the few metres that matter here.
    response: {kind: range_proportional, a: 0.01, b: 0.0, c: 0.0, quantisation: 0.01}
    error: {sigma: 0.0, bias: 0.0}  # no error beyond the response's noise [choice]
    faults:  # injected one at a time by the fault campaigns [SENS, choice]
      - {mode: noise, sigma: 0.5, correlation_time: 1.0,  # persistent, like the Kinect's
         source: "choice: the paper's Fig. 6 range, 0.5 m persistent for 1 s"}
      - {mode: bias, value: 0.5, source: "choice: the yellow band b_Y read long"}
      - {mode: dropout, p: 0.5, correlation_time: 0.5,
         source: "choice: half the scans lost in bursts of about 0.5 s"}
      - {mode: blind, fraction: 0.3, position: 0.5,
         source: "choice: a dirty window straight ahead, 30 % of the rays"}

controller:
  # Stated explicitly [SENS]: Algorithm 1 decides the zone from the nearest reading; the yellow
  # zone steers with a Gaussian weighting over the beams [SIM]. Every add-on beyond Algorithm 1
  # is on [choice: the controller the built-in robots were tuned with]; the report's ablation
  # shows which result depends on which add-on. addons: [] is the paper's Algorithm 1 exactly.
  perception: nearest
  addons: [memory, speed_cap, turn_commit, progress_escape]

fusion:
  correlation: independent  # a single sensor: nothing to correlate
  repair: none
  injection: cholesky

environment:
  # [SecIV] Exp. I (Fig. 4a): 20 boxes of 0.6 m in the walled "25 m-sq" arena, read as
  # 25 m x 25 m ([MODEL] E12).
  arena: {width: 25.0, height: 25.0}
  obstacles:
    count: 20            # [SecIV] -> mu_O = 20 / 625 = 0.032 per m^2
    shape: box           # [SecIV] "0.6 m-cube" obstacles
    side: 0.6            # [SecIV] -> mu_R = 0.3 m
    size_spread: 0.0     # [SecIV] homogeneous obstacles
    clustering_k: null   # [choice] Poisson (uniform) placement, "randomly placed" [SecIV]
  # Model validity domain for this default environment ([MODEL]):
  #   R = mu_R + r_Y = 0.3 + 1.5 = 1.8 m
  #   1 - pi mu_O R^2 = 1 - pi * 0.032 * 1.8^2 = 0.674 > 0  (perfect-sensing time overhead
  #   1/0.674 - 1 = 0.48: the large 1.5 m yellow zone of [T1] makes the robot detour a lot)
  #   per-cycle encounter p = pi v tau R mu_O = pi * 0.46 * 0.032 * 1.8 * 0.032 = 0.0027 <= 1
  # Room to route: boxes cover 7.2 m^2 of 625 m^2 (1.2 %). A gap passable without a
  # yellow-zone entry must be 2 * (0.355 + 1.5) = 3.7 m wide, more than the 2.8 m mean
  # nearest-neighbour centre distance, so the robot often goes around pairs of boxes; the open
  # arena leaves room for that.

missions:
  # [SecIV] "various traversal distances" [choice of 10 m and 20 m]. The simulator keeps start
  # and goal 0.355 + 1.5 + 0.3 = 2.16 m from the walls, leaving a 20.7 m square (diagonal
  # 29.3 m): both fit. At 10 m, R/d = 0.18 and the tool will warn that R << d is only loosely
  # met (the model underestimates T most on short paths, [MODEL] E4); at 20 m R/d = 0.09.
  - length: 10.0
  - length: 20.0

model:
  variant: corrected     # [MODEL] the default variant (errata fixed)

simulation:
  episodes: 1000         # [choice] fewer than the other robots because each step casts 91
                         #   rays; zero collisions in 1000 x 10 m = 10 km still bounds the
                         #   rate at 0.3/km (95 %), below the 0.5/km limit
  max_time_factor: 5.0   # [choice, CONTRACTS default] timeout = 5 d / v

sensitivity:
  sigma_bounds: [0.0, 0.5]   # m [choice]: up to the 0.5 m yellow band, the range the paper
                             #   swept for the 3-DX in Exp. II
  extra_factors:
    # [choice] half to double the default clutter; at 40 boxes
    # 1 - pi mu_O R^2 = 1 - pi * 0.064 * 3.24 = 0.35, still inside the validity domain
    - {path: environment.obstacles.count, bounds: [10, 40]}
  samples: 1024          # [choice] Sobol base sample (power of 2); only 2 factors

acceptance:
  # [choice] pre-deployment criteria. With the default perfect sensing the model gives
  # p_miss = 0, zero collisions and a time overhead of 0.48, so the model criteria pass.
  - {metric: collisions_per_km, max: 0.5, confidence: 0.95}  # at most one red-zone entry per 2 km
  # The 1.5 m yellow zone alone costs 48 % extra time in the model; the limit leaves room for
  # about 0.27 more before the detours are judged unacceptable.
  - {metric: time_overhead, max: 0.75}
  - {metric: p_miss, max: 0.01}           # at most 1 % of yellow-band obstacles missed
  - {metric: success_rate, min: 0.95, confidence: 0.95}
