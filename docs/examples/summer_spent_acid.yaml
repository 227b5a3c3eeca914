name: summer_spent_acid
description: a hot afternoon on the feed with spent, less active acid, a propylene cut then a surge, and a lagging refrigeration loop
initial_temperature: {uniform: [281.0, 285.0]}
setpoint: 283.0
profiles:
  - {type: ramp, target: T_in, t0: 300.0, duration: 1800.0, amplitude: {uniform: [2.0, 4.5]}}
  - {type: step, target: x12_in, t0: {uniform: [600.0, 1200.0]}, amplitude: {uniform: [-0.3, -0.15]}}
  - {type: step, target: x12_in, t0: {uniform: [2100.0, 2700.0]}, amplitude: {uniform: [0.2, 0.4]}}
  - {type: ramp, target: HX, t0: 0.0, duration: 3600.0, amplitude: -0.12}
uncertainty:
  A_factor: {loguniform: [0.55, 0.8]}
  gamma_factor: {uniform: [0.75, 0.95]}
noise_std: 0.1
delay: {randint: [1, 3]}
lag_tau: 30.0
