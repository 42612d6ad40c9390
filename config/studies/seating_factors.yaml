# The seated closings (seating.yaml) where the actuator is not the model: the nominal
# actuator and five drawn from the design's spread, each with a valve force of +-40 N the
# model lacks; against the default plans (plan_seating_goal 0). 3000 rpm, through the
# sensors; 20 cycles of warm-up, then 10 scored.
study: seating_factors
base: bench.yaml
cycles: 10
warmup_cycles: 20
grid:
  controller: [pid, learning]
  plan_seating_goal: [0.0, 0.2]
  plant.loads.disturbance_force: [-40.0, 0.0, 40.0]
  actuator_seed: [-1, 1, 2, 3, 4, 5]
set:
  sensing: sensors
  rpm: 3000.0
