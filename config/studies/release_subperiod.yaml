# Releases between the control ticks (`release_subperiod`, off by default): the transition
# is released at its timed instant within the 0.1 ms control period, the holding coil held
# over the fraction of the period before it (its hold and release voltages mixed, as a
# driver's PWM duty), instead of on the nearest tick (+-1.8 crank degrees at 6000 rpm).
# Each plan law with it off and on, nominal actuator, 3000-6000 rpm, through the sensors,
# 6 sensor-noise seeds per point (one seed's 20 events make a noisy p95). The figure it
# is for: the timing error; the landings say what it costs (the plans are flown, and
# their catches tuned, with the release on a tick: on the true state PID's openings at
# 3000 rpm land at 0.12-0.21 m/s as the release moves through the period, measured).
#   ros2 run emva_ros sweep release_subperiod.yaml
study: release_subperiod
base: bench.yaml
cycles: 10
warmup_cycles: 20
grid:
  controller: [feedforward, pid, lqr, learning]
  release_subperiod: [false, true]
  rpm: [3000.0, 4500.0, 5000.0, 5500.0, 6000.0]
  sensor.seed: {range: [0, 6]}
set:
  actuator_seed: -1
  sensing: sensors
