name: throughput_push
description: an operator pushes throughput (shorter residence time, more olefin) on a humid spring day, raises the setpoint by a degree, and the analyser line has a long dead time
initial_temperature: {uniform: [282.0, 284.0]}
setpoint: 283.0
profiles:
  - {type: ramp, target: theta, t0: {uniform: [300.0, 900.0]}, duration: 900.0, amplitude: {uniform: [0.15, 0.3]}}
  - {type: step, target: x12_in, t0: {uniform: [1500.0, 2100.0]}, amplitude: {uniform: [0.1, 0.3]}}
  - {type: step, target: setpoint, t0: 2400.0, amplitude: 1.0}
  - {type: ramp, target: T_in, t0: 0.0, duration: 3600.0, amplitude: {uniform: [1.0, 3.0]}}
uncertainty:
  A_factor: {loguniform: [0.8, 1.3]}
  E_shift: {uniform: [-1500.0, 1500.0]}
  kLaV_factor: {uniform: [0.7, 1.1]}
noise_std: 0.15
delay: {randint: [4, 6]}
lag_tau: 20.0
rate_limit: 0.3
