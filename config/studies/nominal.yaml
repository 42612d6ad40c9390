# Each controller on the nominal actuator through the sensors, no disturbance, at 600 to
# 6000 rpm (every 500 rpm from 4500 on, where the quick plans fly): issue 13's nominal targets.
# 20 cycles of warm-up, then 10 scored.
study: nominal
base: bench.yaml
cycles: 10
warmup_cycles: 20
grid:
  controller: [open_loop, feedforward, pid, lqr, learning]
  rpm: [600.0, 1500.0, 3000.0, 4500.0, 5000.0, 5500.0, 6000.0]
set:
  actuator_seed: -1
  sensing: sensors
