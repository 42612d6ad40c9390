# What limits the laws, one factor at a time: the nominal actuator at 3000 rpm through the
# sensors, with the supply at 80 % or 100 % and a valve force the model lacks of -40, 0 or
# +40 N (+ opens). 20 cycles of warm-up, then 10 scored.
study: factors
base: bench.yaml
cycles: 10
warmup_cycles: 20
grid:
  controller: [open_loop, feedforward, pid, lqr, learning]
  fault.supply_scale: [0.8, 1.0]
  plant.loads.disturbance_force: [-40.0, 0.0, 40.0]
set:
  actuator_seed: -1
  sensing: sensors
  rpm: 3000.0
