# The catch floor (`catch_floor`, 0.8 by default): within 0.5 mm of the face the feedback
# takes away at most a fifth of the plan's pull (braking by taking the pull away there let
# the springs turn flights back short of the face, and the flux needs about 1 ms to come
# back). The closed loops with it off and at 0.8 on the factors' conditions (the nominal
# actuator, the supply at 80 and 100 %, a valve force of -40, 0, +40 N the model lacks),
# at 3000 rpm through the sensors. Measured once beside it (not in this study): 30 drawn
# actuators, and the robustness grid's first 30 at 3000 and 6000 rpm, within 2 failed
# catches and 0.01 m/s of landing p95 for every law.
#   ros2 run emva_ros sweep catch_floor.yaml
study: catch_floor
base: bench.yaml
cycles: 10
warmup_cycles: 20
grid:
  controller: [pid, lqr, learning]
  catch_floor: [0.0, 0.8]
  fault.supply_scale: [0.8, 1.0]
  plant.loads.disturbance_force: [-40.0, 0.0, 40.0]
set:
  actuator_seed: -1
  sensing: sensors
  rpm: 3000.0
