# The design's spread alone: 30 actuators drawn from config/paper.yaml's `spread`, full
# supply, no added force, 3000 rpm, through the sensors; 20 cycles of warm-up, 10 scored.
study: spread
base: bench.yaml
cycles: 10
warmup_cycles: 20
grid:
  controller: [open_loop, feedforward, pid, lqr, learning]
  actuator_seed: {range: [0, 30]}
set:
  sensing: sensors
  rpm: 3000.0
