# The whole robustness grid without the rebound hold (`hold.rebound` 0, its default 0.85):
# the same points as robustness.yaml (each law x 3000 / 6000 rpm x the nominal actuator and
# 100 drawn from the design's spread, +-40 N the model lacks, supply at 80 %, the same
# draws), the holding flux raised at full voltage while the armature rebounds. Compare its
# rows with the robustness study's point by point. About 17 minutes on a 2-core machine;
# not in the robustness benchmark's list.
#   ros2 run emva_ros sweep rebound_hold_grid.yaml
study: rebound_hold_grid
base: bench.yaml
cycles: 10
warmup_cycles: 20
seed: 13
grid:
  controller: [open_loop, feedforward, pid, lqr, learning]
  hold.rebound: [0.0]
  rpm: [3000.0, 6000.0]
  actuator_seed: {range: [-1, 100]}
random:
  samples: 1
  plant.loads.disturbance_force: {uniform: [-40.0, 40.0]}
set:
  sensing: sensors
  fault.supply_scale: 0.8
