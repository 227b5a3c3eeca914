name: winter_fresh_acid
description: a cold snap on the feed with fresh, more active acid, a setpoint cut and a slow, noisy loop
initial_temperature: {uniform: [280.0, 286.0]}
setpoint: 283.0
profiles:
  - {type: ramp, target: T_in, t0: 600.0, duration: 1200.0, amplitude: {uniform: [-5.0, -3.0]}}
  - {type: step, target: x12_in, t0: {uniform: [1200.0, 2700.0]}, amplitude: {uniform: [0.12, 0.25]}, random_sign: true}
  - {type: ramp, target: HX, t0: 0.0, duration: 3600.0, amplitude: 0.08}
  - {type: step, target: setpoint, t0: 1500.0, amplitude: -1.5}
uncertainty:
  A_factor: {loguniform: [1.2, 1.8]}
  gamma_factor: {uniform: [0.85, 1.0]}
noise_std: 0.2
delay: {randint: [2, 4]}
lag_tau: 45.0
rate_limit: 0.2
