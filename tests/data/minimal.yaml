# A small valid spec for the loader's tests: two sensors, one mission.
name: Test robot
body:
  radius: 0.1
  drive: differential
  wheel_radius: 0.02
  axle_track: 0.1
  max_speed: 0.5
  cruise_speed: 0.25
duty_cycle: 0.05
zones: {red: 0.03, yellow: 0.1}
sensors:
  - name: front
    x: 0.1
    y: 0.0
    heading_deg: 0
    range: 0.5
    weight: 0.6
    error: {sigma: 0.01, bias: 0.0}
  - name: left
    x: 0.0
    y: 0.1
    heading_deg: 90
    range: 0.5
    weight: 0.4
    error: {sigma: 0.02}
fusion:
  correlation: [[1.0, 0.5], [0.5, 1.0]]
environment:
  arena: {width: 5.0, height: 5.0}
  obstacles: {count: 10, shape: cylinder, diameter: 0.3}
missions:
  - length: 3.0
acceptance:
  - {metric: p_miss, max: 0.01}
