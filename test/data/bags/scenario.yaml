# Scenario of the offline golden bags: a torque step, a ramp through zero (direction
# reversal), a sine about zero (reversals at 20 Hz) and a preload change. SI units.
duration: 0.4
rate: 200
torque:
  initial: 0.0
  segments:
    - {type: step, time: 0.02, value: 24.0}
    - {type: ramp, start: 0.12, end: 0.17, to: -24.0}
    - {type: sine, start: 0.25, end: 0.35, amplitude: 12.0, frequency: 20.0}
preload:
  - {type: step, time: 0.36, value: 3.0e-6}
