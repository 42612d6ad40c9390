# Robustness of each controller over the actuators the factory builds (issue 13's
# benchmark): every flight law x engine speed x the nominal actuator and 100 drawn from the
# design's spread (config/paper.yaml, `spread`), each with a valve force the model does not
# have (uniform +-40 N) and the supply sagged to 80 %, through the sensors. 20 cycles of
# warm-up (what `learning` learns in), then 10 scored.
#   ros2 run emva_ros sweep robustness.yaml
study: robustness
base: bench.yaml
cycles: 10
warmup_cycles: 20
seed: 13
grid:
  controller: [open_loop, feedforward, pid, lqr, learning]
  rpm: [3000.0, 6000.0]
  actuator_seed: {range: [-1, 100]}
random:
  samples: 1
  plant.loads.disturbance_force: {uniform: [-40.0, 40.0]}
set:
  sensing: sensors
  fault.supply_scale: 0.8
