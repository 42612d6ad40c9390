# The plan's landing goal (landing_goal.yaml) on the design's spread: 30 actuators drawn
# from config/paper.yaml's `spread` (the same as spread.yaml), full supply, no added
# force, 3000 rpm, through the sensors; 20 cycles of warm-up, then 10 scored.
study: landing_goal_spread
base: bench.yaml
cycles: 10
warmup_cycles: 20
grid:
  controller: [pid, lqr, learning]
  plan_landing_goal: [0.05, 0.15, 0.23]
  actuator_seed: {range: [0, 30]}
set:
  sensing: sensors
  rpm: 3000.0
  plan_quick_goal: 0.0
