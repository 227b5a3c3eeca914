# The declared physical training distribution of the challenger.
#
# Written from the physics of a sulfuric-acid alkylation reactor and from the scenario schema
# (docs/scenarios.md) BEFORE any score on a held-out file; it is not to be tuned against the
# test splits or docs/examples/ (those are for scoring only).
#
# Two levels, because a real plant is handed over with a datasheet:
#   `plant`:    drawn once per training plant (agents/physical.py, `draw_plant`): what its
#               datasheet declares (the dead time, the refrigeration lag, the rate limit of the
#               coolant valve, the sensor's noise). The schema cannot draw a *declared range*,
#               only values inside one, so this level is the generator's.
#   `scenario`: the scenario schema itself, drawn per episode by the env inside the plant's
#               declaration (disturbances, setpoint moves, the true kinetics).
# Each plant becomes one Scenario whose `delay`, `lag_tau`, `rate_limit` and `noise_std` are the
# declared ranges; the NMPC and the student's features read those ranges, never the episode's
# own draws.
name: physical
description: an alkylation reactor of any dead time, lag, valve and sensor, under every upset the schema knows
plant:
  # Transport delay of the analyser line: 0 (a thermocouple in the reactor) to 8 samples
  # (80 s: a sample line of tens of metres at low flow).
  delay_low: {randint: [0, 8]}             # [samples], the declared range's lower end
  # A datasheet gives the dead time within a sample or two (line flow varies with throughput).
  delay_width: {randint: [0, 2]}           # [samples], clipped at 8
  # Refrigeration (effluent refrigeration / compressor) lag: 0 (a direct coolant valve) to
  # 120 s (a compressor and flash drum between the request and the coolant).
  lag_low: {uniform: [0.0, 120.0]}         # [s]
  lag_width: {uniform: [0.0, 30.0]}        # [s], clipped at 120
  # Coolant valve rate limit: none (a fast valve) or 0.05 to 0.5 K/s (a slow actuator, or an
  # operator's move limit on the refrigeration section).
  # No limit on one plant in four: most valves are faster than a 10 s sample.
  rate_limit_none: 0.25                    # share of plants without a declared limit
  rate_limit_low: {loguniform: [0.05, 0.5]}   # [K/s], the declared range's lower end
  rate_limit_ratio: {uniform: [1.0, 2.0]}  # upper end / lower end (valve wear, air pressure)
  # Sensor noise of a reactor thermocouple behind a transmitter: 0 to 0.3 K.
  noise_std: {uniform: [0.0, 0.3]}         # [K], declared and applied as one number
scenario:
  # Start anywhere in the reactor's normal band around the 283 K operating point
  # (H2SO4 alkylation runs at 275-288 K; the paper's setpoint is 283 K).
  initial_temperature: {uniform: [279.0, 287.0]}
  setpoint: 283.0
  # Every profile type (step, ramp, sinusoid, random_walk) and every target (T_in, x12_in, x_h,
  # theta, HX, setpoint) the schema offers. Each upset is present in half the episodes
  # (`mixture` with 0): a plant rarely sees every upset within one hour, and the student must
  # also see the quiet plant.
  profiles:
    # olefin (propylene) feed composition swings with the FCC upstream: up to +/-30 %
    - {type: step, target: x12_in, t0: {uniform: [0.0, 3300.0]}, amplitude: {mixture: [0.0, {uniform: [0.05, 0.3]}]}, random_sign: true}
    # and drifts over tens of minutes as the upstream unit's severity changes: up to +/-10 %
    - {type: ramp, target: x12_in, t0: {uniform: [0.0, 2400.0]}, duration: {uniform: [300.0, 1800.0]}, amplitude: {mixture: [0.0, {uniform: [0.0, 0.1]}]}, random_sign: true}
    # feed temperature: a feed-chiller trip or a change of tank, up to +/-5 K
    - {type: step, target: T_in, t0: {uniform: [0.0, 3300.0]}, amplitude: {mixture: [0.0, {uniform: [0.5, 5.0]}]}, random_sign: true}
    # and the day's ambient swing over the hour, up to +/-3 K
    - {type: ramp, target: T_in, t0: {uniform: [0.0, 1800.0]}, duration: {uniform: [600.0, 3600.0]}, amplitude: {mixture: [0.0, {uniform: [0.0, 3.0]}]}, random_sign: true}
    # throughput (inverse residence time) moved by the operator, step or ramp, up to +/-30 %
    - {type: step, target: theta, t0: {uniform: [0.0, 3300.0]}, amplitude: {mixture: [0.0, {uniform: [0.05, 0.3]}]}, random_sign: true}
    - {type: ramp, target: theta, t0: {uniform: [0.0, 2400.0]}, duration: {uniform: [300.0, 1800.0]}, amplitude: {mixture: [0.0, {uniform: [0.05, 0.3]}]}, random_sign: true}
    # and oscillating with an upstream level loop: up to 8 %, periods of 7-40 min
    - {type: sinusoid, target: theta, amplitude: {mixture: [0.0, {uniform: [0.0, 0.08]}]}, period: {uniform: [400.0, 2400.0]}}
    # isobutane recycle purity wanders with the deisobutanizer: a walk of up to 0.2 %/sqrt(s)
    # bounded at +/-10 %
    - {type: random_walk, target: x_h, sigma: {mixture: [0.0, {uniform: [0.0, 0.002]}]}, bound: 0.1}
    # acid strength falls as the acid is spent (up to -20 % over the hour); a fresh-acid charge
    # or a spent-acid withdrawal steps it by up to +/-10 %
    - {type: ramp, target: HX, t0: {uniform: [0.0, 1800.0]}, duration: {uniform: [600.0, 3600.0]}, amplitude: {mixture: [0.0, {uniform: [-0.2, 0.0]}]}}
    - {type: step, target: HX, t0: {uniform: [0.0, 3300.0]}, amplitude: {mixture: [0.0, {uniform: [0.02, 0.1]}]}, random_sign: true}
    # setpoint steps and ramps at any time (also under dead time): the operator moves the
    # reactor temperature by up to +/-3 K for octane or acid consumption
    - {type: step, target: setpoint, t0: {uniform: [0.0, 3300.0]}, amplitude: {mixture: [0.0, {uniform: [0.5, 3.0]}]}, random_sign: true}
    - {type: ramp, target: setpoint, t0: {uniform: [0.0, 3000.0]}, duration: {uniform: [300.0, 1800.0]}, amplitude: {mixture: [0.0, {uniform: [0.5, 3.0]}]}, random_sign: true}
  # The true plant against the nominal model, over what acid plants span:
  uncertainty:
    # lumped alkylation kinetics are known within a factor of 2 per reaction (acid-catalysed
    # rates vary that much between acid batches and with the acid's water content)
    A_factor: {loguniform: [0.5, 2.0]}
    # activation energies within +/-1 kJ/mol (a few % of E_j; +/-1 K shifts the rates ~2x less)
    E_shift: {uniform: [-1000.0, 1000.0]}
    # the reaction enthalpy group within +/-15 %
    beta_factor: {uniform: [0.85, 1.15]}
    # fouling of the refrigeration tubes only ever lowers heat transfer: to 70 % of clean
    gamma_factor: {uniform: [0.7, 1.0]}
    # mass transfer of the emulsion with the mixer's state and acid/hydrocarbon ratio: 0.6-1.5x
    # (the isobutane chain starves below ~0.48x: the edge is approached, not crossed)
    kLaV_factor: {loguniform: [0.6, 1.5]}
