# What the controllers' failures on the spread come from: the controller's knowledge of
# the actuator (model: its design's nominal actuator, or the actuator on the stand) and of
# its state (sensing: its observer on the sensors, or the true state). 20 actuators drawn
# from config/paper.yaml's `spread`, full supply, no added force, 3000 rpm; 20 cycles of
# warm-up, then 10 scored. Both oracles are for comparison only: a real controller has
# neither. The true state carries no disturbance estimate (the observer's estimate of the
# force the model does not explain, which the laws cancel).
study: knowledge
base: bench.yaml
cycles: 10
warmup_cycles: 20
grid:
  controller: [pid, lqr, learning]
  model: [nominal, oracle]
  sensing: [sensors, oracle]
  actuator_seed: {range: [0, 20]}
set:
  rpm: 3000.0
