# What the plan's landing goal trades: how soft a landing the flight plan aims for on the
# controller's model against how long the flight takes (plan_landing_goal: the plan lands
# its model at or below this speed as early as it can). The default, 0.05 m/s, is out of
# reach on the paper's actuator, so the plans are the softest found (opening 0.078 m/s,
# 8.7 ms); the paper's goal, 0.23 m/s, gives an opening plan of 0.207 m/s in 7.6 ms, which
# fits the default valve event at 4500 rpm. Each goal is flown at every speed here
# (plan_quick_goal 0; by default the quick plans, goal 0.23 m/s, take over where the soft
# ones do not fit the event: above about 4000 rpm). Nominal actuator, through the sensors;
# 20 cycles of warm-up, then 10 scored.
study: landing_goal
base: bench.yaml
cycles: 10
warmup_cycles: 20
grid:
  controller: [feedforward, pid, lqr, learning]
  plan_landing_goal: [0.05, 0.15, 0.23]
  rpm: [3000.0, 4500.0, 6000.0]
set:
  actuator_seed: -1
  sensing: sensors
  plan_quick_goal: 0.0
