# safetykit robot spec: Adept MobileRobots Pioneer 3-DX with a Microsoft Kinect, as simulated
# in Webots for the paper's experiments.
#
# Sources used below, abbreviated in the comments:
#   [T1]     the paper (Biswas, Paul, Bagchi), Table I
#   [SecIV]  the paper, Sec. IV (experiments I and II, Fig. 4a, 5, 6)
#   [proto]  Webots projects/robots/adept/pioneer3/protos/Pioneer3dx.proto (values as
#            collected in docs/robots.md)
#   [kinect] Webots projects/devices/microsoft/protos/Kinect.proto (docs/robots.md)
#   [MODEL]  docs/model.md (erratum E12, validity domain)
#   [SIM]    docs/simulator.md
#   [SENS]   docs/sensors.md (measurement models, fault modes, controller add-ons)
#   [KE12]   K. Khoshelham, S. O. Elberink, "Accuracy and resolution of Kinect depth data for
#            indoor mapping applications", Sensors 12(2):1437-1454, 2012
#   [choice] an engineering choice made for this spec, with the reason next to it
schema: safetykit.robot/1
name: Pioneer 3-DX
description: >-
  Pioneer 3-DX (Webots model) with one Microsoft Kinect depth camera looking forward;
  the paper's Exp. I/II setup (20 boxes of 0.6 m in 25 m x 25 m); nominal Kinect depth noise
  growing with the square of the range.

body:
  # [proto] footprint 0.485 m x 0.381 m. The spec takes a disc; we use the circumscribed
  # radius sqrt(0.2425^2 + 0.1905^2) = 0.308 m [choice]: the disc then contains the whole
  # rectangle, so a clearance the tool reports is never larger than the real one (half the
  # long side, 0.2425 m, would let the corners poke out of the modelled body).
  radius: 0.308
  drive: differential    # [proto] two driven wheels and a caster
  wheel_radius: 0.0975   # [proto] 0.0975 m
  axle_track: 0.33       # [proto] 0.33 m
  max_speed: 1.2         # [T1] 1.2 m/s (= [proto] 12.3 rad/s x 0.0975 m)
  cruise_speed: 0.45     # [T1] average velocity 0.45 m/s. (The Webots sample controller
                         #   cruises at 5 rad/s x 0.0975 m = 0.49 m/s.)

duty_cycle: 0.032        # s. The paper does not state tau; 32 ms is Webots' default
                         #   WorldInfo.basicTimeStep [choice: assumed for the paper's worlds].

zones:
  red: 0.5               # [T1] r_R = 0.5 m
  yellow: 1.0            # [T1] r_Y = 1.0 m  -> yellow band b_Y = 0.5 m

sensors:
  - name: kinect
    kind: depth_camera
    x: 0.0               # [kinect/robots.md] mounted centred on the robot; no offset is given,
    y: 0.0               #   so the camera sits at the body centre [choice], 0.24 m behind the
                         #   front edge (range 3.5 m still reaches 3.5 - 0.308 = 3.19 m past
                         #   the outline, well beyond the 1.0 m yellow zone).
    heading_deg: 0.0     # looks straight ahead
    range: 3.5           # [T1] and [kinect] 3.5 m. Note: a real Kinect v1 cannot measure
                         #   closer than roughly 0.5-0.8 m; this spec format has no minimum
                         #   range, so that blind zone is not modelled.
    fov_deg: 57.3        # [kinect] horizontal field of view 1.0 rad = 57.3 deg in Webots.
                         #   [T1] lists 70.6 deg x 60 deg; we follow the model the paper ran.
    rays: 32             # [choice] the Webots sample controller reads one image row; 32 rays
                         #   (1.8 deg apart) stand for that row. A 0.6 m box at the full 3.5 m
                         #   spans about 10 deg, i.e. 5 or more rays, so nothing slips between.
    weight: 1.0          # the only sensor carries all the fusion weight
    # no steering: for depth cameras the simulator steers with a Gaussian weighting over the
    # beams [SIM], like the Webots sample controller.
    # response: the Kinect's random depth error grows quadratically with range and reaches
    #   about 4 cm at 5 m [KE12]: sigma(d) = c d^2 with c = 0.04 / 5^2 = 0.0016 per metre,
    #   drawn per ray and cycle (0.4 mm at 0.5 m, 2.7 mm at the 1.3 m yellow threshold, 2 cm at
    #   3.5 m). [KE12] also finds the depth resolution coarsening quadratically (about 7 cm at
    #   5 m); a constant quantisation step cannot express that, so none is set [choice].
    response: {kind: range_proportional, a: 0.0, b: 0.0, c: 0.0016}
    error: {sigma: 0.0, bias: 0.0}  # no error beyond the response's noise [choice]
    faults:  # injected one at a time by the fault campaigns [SENS, choice]
      - {mode: noise, sigma: 0.5, correlation_time: 1.0,
         source: "choice: the paper's Fig. 6 range, 0.5 m persistent for 1 s"}
      - {mode: bias, value: 0.5, source: "choice: the yellow band b_Y read long"}
      - {mode: dropout, p: 0.5, correlation_time: 0.5,
         source: "choice: half the frames lost in bursts of about 0.5 s"}
      - {mode: blind, fraction: 0.5, position: 0.5,
         source: "choice: the central half of the image row blind"}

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
  # [SecIV] Exp. I (Fig. 4a) and Exp. II (Fig. 5): 20 boxes of 0.6 m, walled "25 m-sq" arena,
  # read as 25 m x 25 m ([MODEL] E12: at 25 m^2 every Pioneer setup is outside the model domain).
  arena: {width: 25.0, height: 25.0}
  obstacles:
    count: 20            # [SecIV] -> mu_O = 20 / 625 = 0.032 per m^2
    shape: box           # [SecIV] "0.6 m-cube" obstacles
    side: 0.6            # [SecIV] -> mu_R = 0.3 m
    size_spread: 0.0     # [SecIV] homogeneous obstacles
    clustering_k: null   # [choice] Poisson (uniform) placement, "randomly placed" [SecIV]
  # Model validity domain for this default environment ([MODEL]):
  #   R = mu_R + r_Y = 0.3 + 1.0 = 1.3 m
  #   1 - pi mu_O R^2 = 1 - pi * 0.032 * 1.3^2 = 0.830 > 0  (perfect-sensing time overhead
  #   1/0.830 - 1 = 0.20)
  #   per-cycle encounter p = pi v tau R mu_O = pi * 0.45 * 0.032 * 1.3 * 0.032 = 0.0019 <= 1
  # Room to route: the boxes cover 20 * 0.36 = 7.2 m^2 of 625 m^2 (1.2 %); passing between two
  # boxes without a yellow-zone entry needs 2 * (0.308 + 1.0) = 2.6 m, while the mean
  # nearest-neighbour centre distance is 0.5 / sqrt(0.032) = 2.8 m, so close pairs are routed
  # around rather than through.

missions:
  # [SecIV] "various traversal distances" [choice of 10 m and 20 m]. The simulator keeps start
  # and goal 0.308 + 1.0 + 0.3 = 1.61 m from the walls, leaving a 21.8 m square (diagonal
  # 30.8 m), so both fit easily. At 10 m, R/d = 0.13: the tool will warn that R << d is only
  # loosely met (the model underestimates T most on short paths, [MODEL] E4).
  - length: 10.0
  - length: 20.0

model:
  variant: corrected     # [MODEL] the default variant (errata fixed)

simulation:
  episodes: 2000         # [choice] zero collisions in 2000 x 10 m = 20 km bounds the rate
                         #   at 0.15/km (95 %)
  max_time_factor: 5.0   # [choice, CONTRACTS default] timeout = 5 d / v

sensitivity:
  sigma_bounds: [0.0, 0.5]   # m [choice]: up to the 0.5 m yellow band; covers the paper's
                             #   Exp. II sweep sigma = 0.1 ... 0.5 (Fig. 6)
  extra_factors:
    # [choice] half to double the default clutter; at 40 boxes
    # 1 - pi mu_O R^2 = 1 - pi * 0.064 * 1.69 = 0.66, still inside the validity domain
    - {path: environment.obstacles.count, bounds: [10, 40]}
  samples: 1024          # [choice] Sobol base sample (power of 2); only 2 factors

acceptance:
  # [choice] pre-deployment criteria. With the default perfect sensing the model gives
  # p_miss = 0, zero collisions and a time overhead of 0.20, so the model criteria pass.
  - {metric: collisions_per_km, max: 0.5, confidence: 0.95}  # at most one red-zone entry per 2 km
  - {metric: time_overhead, max: 0.5}     # E[T] / (d/v) - 1; model 0.20 at perfect sensing
  - {metric: p_miss, max: 0.01}           # at most 1 % of yellow-band obstacles missed
  - {metric: success_rate, min: 0.95, confidence: 0.95}
