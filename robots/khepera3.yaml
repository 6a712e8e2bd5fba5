# safetykit robot spec: K-Team Khepera III, as simulated in Webots for the paper's experiments.
#
# Sources used below, abbreviated in the comments:
#   [T1]     the paper (Biswas, Paul, Bagchi), Table I
#   [SecIV]  the paper, Sec. IV (experiments I-IV, Fig. 4, 7)
#   [proto]  Webots projects/robots/k-team/khepera3/protos/Khepera3.proto and
#            Khepera3_DistanceSensor.proto (values as collected in docs/robots.md)
#   [brait]  Webots projects/default/controllers/braitenberg/braitenberg.c
#   [MODEL]  docs/model.md (errata E10-E14, validity domain)
#   [SENS]   docs/sensors.md (measurement models, fault modes, controller add-ons)
#   [choice] an engineering choice made for this spec, with the reason next to it
schema: safetykit.robot/1
name: Khepera III
description: >-
  K-Team Khepera III (Webots model) with its ring of 9 infrared proximity sensors ds0-ds8
  and the Webots Braitenberg avoidance weights; the paper's Exp. III/IV setup. Nominal
  sensing is realistic: the Webots infrared lookup table with its own relative noise.

body:
  radius: 0.064          # [proto] body cylinder radius 0.064 m
  drive: differential    # [proto] two driven wheels
  wheel_radius: 0.0212   # [proto] wheel radius 0.0212 m
  axle_track: 0.0916     # [proto] distance between the wheels 0.0916 m
  max_speed: 0.3         # [T1] max velocity 0.3 m/s. The Webots motor limit is higher:
                         #   19.1 rad/s x 0.0212 m = 0.405 m/s [proto]; we keep the paper's value.
  cruise_speed: 0.21     # [T1] average velocity 0.21 m/s (v of the model). For comparison,
                         #   [brait] cruises at about 0.226 m/s when nothing is in sight.

duty_cycle: 0.032        # s. The paper does not state tau; 32 ms is Webots' default
                         #   WorldInfo.basicTimeStep, which [brait] uses as its control step.

zones:
  red: 0.026             # [T1] r_R = 0.026 m (about raw IR value 1500 in the lookup table [proto])
  yellow: 0.086          # [T1] r_Y = 0.086 m (about raw IR value 100 [proto])
# Yellow band b_Y = 0.086 - 0.026 = 0.060 m.

# Sensor poses x, y (m, robot frame: x forward, y left) and beam headings (deg, 0 = forward,
# counter-clockwise positive) are from [proto]; ds7's heading is -140.8 deg in the model (not
# the mirror image -129.2 of ds0). steering = the (left, right) wheel weights of the
# Braitenberg matrix in [brait].
# range: 0.5 m is the max range of [T1]. The IR response is nearly flat beyond about 0.1 m
#   (raw value 60 at 0.1035 m, 10 at 0.351 m in the [proto] lookup table), so the useful range
#   is about 0.1 m; that still covers the whole yellow zone (0.086 m from the outline).
# fov_deg 0, rays 1: each IR is modelled as a single ray [choice; the Webots IR is one ray].
# weight: the paper's fusion weights w [SecIV, Exp. III]; they are the row sums of |M| of
#   [brait] divided by their total (10k, 60k, 80k, 140k, 130k, 90k, 60k, 10k, 20k out of 600k),
#   truncated to three decimals, so they sum to 0.996, not 1 ([MODEL] E10). Kept as printed:
#   safetykit normalises them to 1 and warns about the sum.
# response: the Webots infrared response of every ds sensor [proto, Khepera3_DistanceSensor.proto,
#   "calibrated using data collected from a real Khepera III", Vishay TCRT5000]: rows of
#   (distance from the sensor in m, raw value, noise standard deviation as a fraction of the
#   value). The controller receives these raw values (about 100 at r_Y = 0.086 m, 1500 at
#   r_R = 0.026 m); the zone thresholds are mapped through the same table [SENS]. The noise
#   column is the sensor's nominal noise: the default assessment is of this realistically
#   imperfect robot. No quantisation: the Webots model has none (resolution -1).
# error: sigma 0, bias 0 (units: m, the default): no error beyond the table's own noise
#   [choice]. (The paper's Exp. III sigma = 1 is probably in raw IR units: error {sigma: 1,
#   units: raw}, 0.39 mm at r_Y, has no measurable effect [MODEL] E14, [SENS].)
# faults: what the fault campaigns inject, one at a time [SENS, choice]: a persistent error
#   of 0.05 m (T = 1 s: a dirty or misaligned sensor), a bias reading the whole yellow band
#   b_Y = 0.06 m long, the reading stuck far (0.5 m: sees nothing), half the readings lost
#   (no return) in bursts of about 0.5 s, and a noisy receiver, 30 raw units white (12 mm at
#   r_Y, but decimetres where the table is flat). (A reading stuck near, 0 m, on any sensor
#   holds this `nearest` robot in the red zone for good: it never arrives [SENS]; left out
#   here because it does so on every sensor alike.)
sensors:
  - name: ds0
    kind: infrared
    x: -0.0404
    y: 0.0496
    heading_deg: 129.2
    range: 0.5
    fov_deg: 0
    rays: 1
    weight: 0.016
    steering: [-5000, -5000]
    error: {sigma: 0.0, bias: 0.0}
    response:
      kind: lookup_table
      table: [[0.0, 3983, 0.0015], [0.0045, 3967, 0.0010], [0.0090, 3947, 0.0024],
              [0.0135, 3561, 0.0955], [0.0180, 2645, 0.1913], [0.0225, 1945, 0.2228],
              [0.0270, 1426, 0.2336], [0.0315, 1093, 0.2315], [0.0360, 841, 0.2403],
              [0.0405, 653, 0.2669], [0.0495, 420, 0.2315], [0.0585, 284, 0.2059],
              [0.0675, 193, 0.1462], [0.0765, 138, 0.1477], [0.0855, 101, 0.1195],
              [0.0945, 78, 0.1478], [0.1035, 60, 0.2162], [0.1530, 23, 0.5235],
              [0.2520, 11, 0.8371], [0.3510, 10, 0.9243], [0.4455, 7, 1.0]]
    faults:
      - {mode: noise, sigma: 0.05, correlation_time: 1.0,
         source: "choice: a dirty or misaligned sensor, 0.05 m persistent for 1 s [SENS]"}
      - {mode: bias, value: 0.06, source: "choice: the whole yellow band b_Y read long [SENS]"}
      - {mode: stuck, value: 0.5, source: "choice: frozen at the 0.5 m range, sees nothing"}
      - {mode: dropout, p: 0.5, correlation_time: 0.5,
         source: "choice: half the readings lost in bursts of about 0.5 s [SENS]"}
      - {mode: noise, sigma: 30, units: raw,
         source: "choice: a noisy receiver, 30 raw units white (12 mm at r_Y)"}
  - name: ds1
    kind: infrared
    x: 0.0148
    y: 0.0630
    heading_deg: 76.7
    range: 0.5
    fov_deg: 0
    rays: 1
    weight: 0.1
    steering: [-20000, 40000]
    error: {sigma: 0.0, bias: 0.0}
    response:
      kind: lookup_table
      table: [[0.0, 3983, 0.0015], [0.0045, 3967, 0.0010], [0.0090, 3947, 0.0024],
              [0.0135, 3561, 0.0955], [0.0180, 2645, 0.1913], [0.0225, 1945, 0.2228],
              [0.0270, 1426, 0.2336], [0.0315, 1093, 0.2315], [0.0360, 841, 0.2403],
              [0.0405, 653, 0.2669], [0.0495, 420, 0.2315], [0.0585, 284, 0.2059],
              [0.0675, 193, 0.1462], [0.0765, 138, 0.1477], [0.0855, 101, 0.1195],
              [0.0945, 78, 0.1478], [0.1035, 60, 0.2162], [0.1530, 23, 0.5235],
              [0.2520, 11, 0.8371], [0.3510, 10, 0.9243], [0.4455, 7, 1.0]]
    faults:
      - {mode: noise, sigma: 0.05, correlation_time: 1.0,
         source: "choice: a dirty or misaligned sensor, 0.05 m persistent for 1 s [SENS]"}
      - {mode: bias, value: 0.06, source: "choice: the whole yellow band b_Y read long [SENS]"}
      - {mode: stuck, value: 0.5, source: "choice: frozen at the 0.5 m range, sees nothing"}
      - {mode: dropout, p: 0.5, correlation_time: 0.5,
         source: "choice: half the readings lost in bursts of about 0.5 s [SENS]"}
      - {mode: noise, sigma: 30, units: raw,
         source: "choice: a noisy receiver, 30 raw units white (12 mm at r_Y)"}
  - name: ds2
    kind: infrared
    x: 0.0488
    y: 0.0454
    heading_deg: 42.8
    range: 0.5
    fov_deg: 0
    rays: 1
    weight: 0.133
    steering: [-30000, 50000]
    error: {sigma: 0.0, bias: 0.0}
    response:
      kind: lookup_table
      table: [[0.0, 3983, 0.0015], [0.0045, 3967, 0.0010], [0.0090, 3947, 0.0024],
              [0.0135, 3561, 0.0955], [0.0180, 2645, 0.1913], [0.0225, 1945, 0.2228],
              [0.0270, 1426, 0.2336], [0.0315, 1093, 0.2315], [0.0360, 841, 0.2403],
              [0.0405, 653, 0.2669], [0.0495, 420, 0.2315], [0.0585, 284, 0.2059],
              [0.0675, 193, 0.1462], [0.0765, 138, 0.1477], [0.0855, 101, 0.1195],
              [0.0945, 78, 0.1478], [0.1035, 60, 0.2162], [0.1530, 23, 0.5235],
              [0.2520, 11, 0.8371], [0.3510, 10, 0.9243], [0.4455, 7, 1.0]]
    faults:
      - {mode: noise, sigma: 0.05, correlation_time: 1.0,
         source: "choice: a dirty or misaligned sensor, 0.05 m persistent for 1 s [SENS]"}
      - {mode: bias, value: 0.06, source: "choice: the whole yellow band b_Y read long [SENS]"}
      - {mode: stuck, value: 0.5, source: "choice: frozen at the 0.5 m range, sees nothing"}
      - {mode: dropout, p: 0.5, correlation_time: 0.5,
         source: "choice: half the readings lost in bursts of about 0.5 s [SENS]"}
      - {mode: noise, sigma: 30, units: raw,
         source: "choice: a noisy receiver, 30 raw units white (12 mm at r_Y)"}
  - name: ds3
    kind: infrared
    x: 0.0656
    y: 0.0155
    heading_deg: 13.3
    range: 0.5
    fov_deg: 0
    rays: 1
    weight: 0.233
    steering: [-70000, 70000]
    error: {sigma: 0.0, bias: 0.0}
    response:
      kind: lookup_table
      table: [[0.0, 3983, 0.0015], [0.0045, 3967, 0.0010], [0.0090, 3947, 0.0024],
              [0.0135, 3561, 0.0955], [0.0180, 2645, 0.1913], [0.0225, 1945, 0.2228],
              [0.0270, 1426, 0.2336], [0.0315, 1093, 0.2315], [0.0360, 841, 0.2403],
              [0.0405, 653, 0.2669], [0.0495, 420, 0.2315], [0.0585, 284, 0.2059],
              [0.0675, 193, 0.1462], [0.0765, 138, 0.1477], [0.0855, 101, 0.1195],
              [0.0945, 78, 0.1478], [0.1035, 60, 0.2162], [0.1530, 23, 0.5235],
              [0.2520, 11, 0.8371], [0.3510, 10, 0.9243], [0.4455, 7, 1.0]]
    faults:
      - {mode: noise, sigma: 0.05, correlation_time: 1.0,
         source: "choice: a dirty or misaligned sensor, 0.05 m persistent for 1 s [SENS]"}
      - {mode: bias, value: 0.06, source: "choice: the whole yellow band b_Y read long [SENS]"}
      - {mode: stuck, value: 0.5, source: "choice: frozen at the 0.5 m range, sees nothing"}
      - {mode: dropout, p: 0.5, correlation_time: 0.5,
         source: "choice: half the readings lost in bursts of about 0.5 s [SENS]"}
      - {mode: noise, sigma: 30, units: raw,
         source: "choice: a noisy receiver, 30 raw units white (12 mm at r_Y)"}
  - name: ds4
    kind: infrared
    x: 0.0656
    y: -0.0155
    heading_deg: -13.4
    range: 0.5
    fov_deg: 0
    rays: 1
    weight: 0.216
    steering: [70000, -60000]
    error: {sigma: 0.0, bias: 0.0}
    response:
      kind: lookup_table
      table: [[0.0, 3983, 0.0015], [0.0045, 3967, 0.0010], [0.0090, 3947, 0.0024],
              [0.0135, 3561, 0.0955], [0.0180, 2645, 0.1913], [0.0225, 1945, 0.2228],
              [0.0270, 1426, 0.2336], [0.0315, 1093, 0.2315], [0.0360, 841, 0.2403],
              [0.0405, 653, 0.2669], [0.0495, 420, 0.2315], [0.0585, 284, 0.2059],
              [0.0675, 193, 0.1462], [0.0765, 138, 0.1477], [0.0855, 101, 0.1195],
              [0.0945, 78, 0.1478], [0.1035, 60, 0.2162], [0.1530, 23, 0.5235],
              [0.2520, 11, 0.8371], [0.3510, 10, 0.9243], [0.4455, 7, 1.0]]
    faults:
      - {mode: noise, sigma: 0.05, correlation_time: 1.0,
         source: "choice: a dirty or misaligned sensor, 0.05 m persistent for 1 s [SENS]"}
      - {mode: bias, value: 0.06, source: "choice: the whole yellow band b_Y read long [SENS]"}
      - {mode: stuck, value: 0.5, source: "choice: frozen at the 0.5 m range, sees nothing"}
      - {mode: dropout, p: 0.5, correlation_time: 0.5,
         source: "choice: half the readings lost in bursts of about 0.5 s [SENS]"}
      - {mode: noise, sigma: 30, units: raw,
         source: "choice: a noisy receiver, 30 raw units white (12 mm at r_Y)"}
  - name: ds5
    kind: infrared
    x: 0.0488
    y: -0.0454
    heading_deg: -42.9
    range: 0.5
    fov_deg: 0
    rays: 1
    weight: 0.149
    steering: [50000, -40000]
    error: {sigma: 0.0, bias: 0.0}
    response:
      kind: lookup_table
      table: [[0.0, 3983, 0.0015], [0.0045, 3967, 0.0010], [0.0090, 3947, 0.0024],
              [0.0135, 3561, 0.0955], [0.0180, 2645, 0.1913], [0.0225, 1945, 0.2228],
              [0.0270, 1426, 0.2336], [0.0315, 1093, 0.2315], [0.0360, 841, 0.2403],
              [0.0405, 653, 0.2669], [0.0495, 420, 0.2315], [0.0585, 284, 0.2059],
              [0.0675, 193, 0.1462], [0.0765, 138, 0.1477], [0.0855, 101, 0.1195],
              [0.0945, 78, 0.1478], [0.1035, 60, 0.2162], [0.1530, 23, 0.5235],
              [0.2520, 11, 0.8371], [0.3510, 10, 0.9243], [0.4455, 7, 1.0]]
    faults:
      - {mode: noise, sigma: 0.05, correlation_time: 1.0,
         source: "choice: a dirty or misaligned sensor, 0.05 m persistent for 1 s [SENS]"}
      - {mode: bias, value: 0.06, source: "choice: the whole yellow band b_Y read long [SENS]"}
      - {mode: stuck, value: 0.5, source: "choice: frozen at the 0.5 m range, sees nothing"}
      - {mode: dropout, p: 0.5, correlation_time: 0.5,
         source: "choice: half the readings lost in bursts of about 0.5 s [SENS]"}
      - {mode: noise, sigma: 30, units: raw,
         source: "choice: a noisy receiver, 30 raw units white (12 mm at r_Y)"}
  - name: ds6
    kind: infrared
    x: 0.0148
    y: -0.0630
    heading_deg: -76.8
    range: 0.5
    fov_deg: 0
    rays: 1
    weight: 0.1
    steering: [40000, -20000]
    error: {sigma: 0.0, bias: 0.0}
    response:
      kind: lookup_table
      table: [[0.0, 3983, 0.0015], [0.0045, 3967, 0.0010], [0.0090, 3947, 0.0024],
              [0.0135, 3561, 0.0955], [0.0180, 2645, 0.1913], [0.0225, 1945, 0.2228],
              [0.0270, 1426, 0.2336], [0.0315, 1093, 0.2315], [0.0360, 841, 0.2403],
              [0.0405, 653, 0.2669], [0.0495, 420, 0.2315], [0.0585, 284, 0.2059],
              [0.0675, 193, 0.1462], [0.0765, 138, 0.1477], [0.0855, 101, 0.1195],
              [0.0945, 78, 0.1478], [0.1035, 60, 0.2162], [0.1530, 23, 0.5235],
              [0.2520, 11, 0.8371], [0.3510, 10, 0.9243], [0.4455, 7, 1.0]]
    faults:
      - {mode: noise, sigma: 0.05, correlation_time: 1.0,
         source: "choice: a dirty or misaligned sensor, 0.05 m persistent for 1 s [SENS]"}
      - {mode: bias, value: 0.06, source: "choice: the whole yellow band b_Y read long [SENS]"}
      - {mode: stuck, value: 0.5, source: "choice: frozen at the 0.5 m range, sees nothing"}
      - {mode: dropout, p: 0.5, correlation_time: 0.5,
         source: "choice: half the readings lost in bursts of about 0.5 s [SENS]"}
      - {mode: noise, sigma: 30, units: raw,
         source: "choice: a noisy receiver, 30 raw units white (12 mm at r_Y)"}
  - name: ds7
    kind: infrared
    x: -0.0404
    y: -0.0496
    heading_deg: -140.8
    range: 0.5
    fov_deg: 0
    rays: 1
    weight: 0.016
    steering: [-5000, -5000]
    error: {sigma: 0.0, bias: 0.0}
    response:
      kind: lookup_table
      table: [[0.0, 3983, 0.0015], [0.0045, 3967, 0.0010], [0.0090, 3947, 0.0024],
              [0.0135, 3561, 0.0955], [0.0180, 2645, 0.1913], [0.0225, 1945, 0.2228],
              [0.0270, 1426, 0.2336], [0.0315, 1093, 0.2315], [0.0360, 841, 0.2403],
              [0.0405, 653, 0.2669], [0.0495, 420, 0.2315], [0.0585, 284, 0.2059],
              [0.0675, 193, 0.1462], [0.0765, 138, 0.1477], [0.0855, 101, 0.1195],
              [0.0945, 78, 0.1478], [0.1035, 60, 0.2162], [0.1530, 23, 0.5235],
              [0.2520, 11, 0.8371], [0.3510, 10, 0.9243], [0.4455, 7, 1.0]]
    faults:
      - {mode: noise, sigma: 0.05, correlation_time: 1.0,
         source: "choice: a dirty or misaligned sensor, 0.05 m persistent for 1 s [SENS]"}
      - {mode: bias, value: 0.06, source: "choice: the whole yellow band b_Y read long [SENS]"}
      - {mode: stuck, value: 0.5, source: "choice: frozen at the 0.5 m range, sees nothing"}
      - {mode: dropout, p: 0.5, correlation_time: 0.5,
         source: "choice: half the readings lost in bursts of about 0.5 s [SENS]"}
      - {mode: noise, sigma: 30, units: raw,
         source: "choice: a noisy receiver, 30 raw units white (12 mm at r_Y)"}
  - name: ds8
    kind: infrared
    x: -0.0550
    y: 0.0
    heading_deg: 180.0
    range: 0.5
    fov_deg: 0
    rays: 1
    weight: 0.033
    steering: [-10000, -10000]
    error: {sigma: 0.0, bias: 0.0}
    response:
      kind: lookup_table
      table: [[0.0, 3983, 0.0015], [0.0045, 3967, 0.0010], [0.0090, 3947, 0.0024],
              [0.0135, 3561, 0.0955], [0.0180, 2645, 0.1913], [0.0225, 1945, 0.2228],
              [0.0270, 1426, 0.2336], [0.0315, 1093, 0.2315], [0.0360, 841, 0.2403],
              [0.0405, 653, 0.2669], [0.0495, 420, 0.2315], [0.0585, 284, 0.2059],
              [0.0675, 193, 0.1462], [0.0765, 138, 0.1477], [0.0855, 101, 0.1195],
              [0.0945, 78, 0.1478], [0.1035, 60, 0.2162], [0.1530, 23, 0.5235],
              [0.2520, 11, 0.8371], [0.3510, 10, 0.9243], [0.4455, 7, 1.0]]
    faults:
      - {mode: noise, sigma: 0.05, correlation_time: 1.0,
         source: "choice: a dirty or misaligned sensor, 0.05 m persistent for 1 s [SENS]"}
      - {mode: bias, value: 0.06, source: "choice: the whole yellow band b_Y read long [SENS]"}
      - {mode: stuck, value: 0.5, source: "choice: frozen at the 0.5 m range, sees nothing"}
      - {mode: dropout, p: 0.5, correlation_time: 0.5,
         source: "choice: half the readings lost in bursts of about 0.5 s [SENS]"}
      - {mode: noise, sigma: 30, units: raw,
         source: "choice: a noisy receiver, 30 raw units white (12 mm at r_Y)"}

controller:
  # Stated explicitly [SENS]: Algorithm 1 decides the zone from the nearest reading; its yellow
  # zone steers with the Webots Braitenberg vehicle on the raw values [brait]:
  # speed_i = sum_j speed_unit M[j][i] (1 - value_j / value_range), speed_unit = 0.00053429
  # rad/s and value_range = 2000 for the Khepera III. The add-ons beyond Algorithm 1 are all on
  # [choice: the controller the built-in robots were tuned with]; the report's ablation shows
  # which result depends on which of them. addons: [] is the paper's Algorithm 1 exactly.
  perception: nearest
  addons: [memory, speed_cap, turn_commit, progress_escape]
  braitenberg: {speed_unit: 0.00053429, value_range: 2000}

fusion:
  # [SecIV, Exp. IV] and [MODEL]: neighbouring sensors share error, fading with separation.
  # First row of the circulant matrix, diagonal first, C[i,j] = row[(j - i) mod 9]; this is the
  # paper's rho_5 = [0.2, 0.4, 0.6, 0.8, 1.0, 0.8, 0.6, 0.4, 0.2] re-centred on the diagonal.
  # It is positive definite (eigenvalues 0.0566 ... 5.0, [MODEL]), so no repair is needed.
  # It correlates the error: terms (sigma, bias) and the correlated noise-fault campaign; the
  # table's own noise is independent from sensor to sensor.
  correlation: {circulant: [1.0, 0.8, 0.6, 0.4, 0.2, 0.2, 0.4, 0.6, 0.8]}
  repair: none
  injection: cholesky    # [SecIV, Exp. IV] E_c = L E with C = L L^T ([MODEL] E11)

environment:
  # The paper's Exp. IV / Fig. 7 setup [SecIV]: 15 boxes of 0.4 m in a walled "25 m-sq" arena,
  # read as 25 m^2 = 5 m x 5 m for Khepera III ([MODEL] E12: the Khepera results only show an
  # effect at that size).
  arena: {width: 5.0, height: 5.0}
  obstacles:
    count: 15            # [SecIV] 15 obstacles -> mu_O = 15 / 25 = 0.6 per m^2
    shape: box           # [SecIV] "0.4 m-cube" obstacles
    side: 0.4            # [SecIV] -> mu_R = 0.2 m
    size_spread: 0.0     # [SecIV] "homogeneous obstacles"
    clustering_k: null   # [choice] Poisson (uniform) placement, as "randomly placed" [SecIV]
  # Model validity domain for this default environment ([MODEL]):
  #   R = mu_R + r_Y = 0.2 + 0.086 = 0.286 m
  #   1 - pi mu_O R^2 = 1 - pi * 0.6 * 0.286^2 = 0.846 > 0  (perfect-sensing time overhead
  #   1/0.846 - 1 = 0.18)
  #   per-cycle encounter p = pi v tau R mu_O = pi * 0.21 * 0.032 * 0.286 * 0.6 = 0.0036 <= 1
  # Room to route: the boxes cover 15 * 0.16 = 2.4 m^2 (about 10 % of the floor). To pass a
  # gap without entering the yellow zone the robot needs 2 * (0.064 + 0.086) = 0.30 m. The mean
  # nearest-neighbour centre distance of 15 Poisson points in 25 m^2 is 0.5 / sqrt(0.6) = 0.65 m,
  # so some neighbouring boxes leave gaps narrower than that, but with 90 % of the floor free
  # there is almost always a way around them; stuck episodes show up as timeouts.

missions:
  # The simulator keeps start and goal clear of the walls by body radius + r_Y + 0.3 m
  # = 0.064 + 0.086 + 0.3 = 0.45 m, leaving a 4.1 m x 4.1 m square (diagonal 5.8 m). The
  # paper's d = 10 m cannot be a straight path in a 5 m x 5 m arena (diagonal 7.07 m), so [choice]:
  - length: 3.0          # m, R/d = 0.095, just inside the model's R << d guidance (warns at 0.1)
  - length: 4.0          # m, well inside the 5.8 m usable diagonal
  # An L-shaped patrol along two sides and up the third; every waypoint stays 0.6 m from the
  # walls (more than the 0.45 m margin). Length 3.8 + 3.8 = 7.6 m.
  - waypoints: [[0.6, 0.6], [4.4, 0.6], [4.4, 4.4]]

model:
  variant: corrected     # [MODEL] the default variant (errata fixed)

simulation:
  episodes: 2000         # [choice] enough for the 95 % bounds of the criteria below
                         #   (zero collisions in 2000 x 3 m = 6 km bounds the rate at 0.5/km)
  max_time_factor: 5.0   # [choice, CONTRACTS default] timeout = 5 d / v

sensitivity:
  sigma_bounds: [0.0, 0.05]  # m [choice]: from perfect up to 0.05 m, close to the 0.06 m
                             #   yellow band, where misses become likely
  extra_factors:
    # [choice] clutter from a third of the default to two thirds more; at 25 boxes
    # 1 - pi mu_O R^2 = 1 - pi * 1.0 * 0.286^2 = 0.74, still inside the validity domain
    - {path: environment.obstacles.count, bounds: [5, 25]}
  samples: 4096          # [choice] Sobol base sample (power of 2); 9 sensors + 1 extra factor

acceptance:
  # [choice] pre-deployment criteria. The closed-form model sees the error: terms only (sigma
  # 0 here; the table's own noise is the simulator's), so it gives p_miss = 0, zero
  # collisions and a time overhead of 0.18, and the model criteria pass.
  # A Khepera mission is only a few metres: the collision limit is per km but judged on a 95 %
  # upper bound, and zero collisions over the 6 km of the shortest mission bounds it at
  # about 0.5/km, so the limit is set at 2 per km (one red-zone entry per 500 m driven).
  - {metric: collisions_per_km, max: 2.0, confidence: 0.95}
  - {metric: time_overhead, max: 0.5}     # E[T] / (d/v) - 1; model 0.18 at perfect sensing
  - {metric: p_miss, max: 0.01}           # at most 1 % of yellow-band obstacles missed
  - {metric: success_rate, min: 0.95, confidence: 0.95}
