# Soft seating on Table 2's stem: closings planned for the valve's seat as well as the
# armature's landing (plan_seating_goal > 0: a late catch-flux ramp so that the pair reaches
# the seat slowly with the pull already built, then the armature flown into its face; 0:
# the default plans, the armature's landing alone, which seat the valve at about 1.7 m/s).
# The seated plan reaches the seat at the edge of a stall, so the feedback laws fly it
# alone until the estimated valve seats. Nominal actuator, through the sensors; 20 cycles
# of warm-up, then 10 scored. seating_factors.yaml flies it on drawn actuators and with a
# valve force the model lacks.
study: seating
base: bench.yaml
cycles: 10
warmup_cycles: 20
grid:
  controller: [feedforward, pid, lqr, learning]
  plan_seating_goal: [0.0, 0.1, 0.2]
  rpm: [1500.0, 3000.0, 4500.0]
set:
  actuator_seed: -1
  sensing: sensors
