# PID's catch guard (`pid.catch_guard`, 1 by default, 0.5 until its last change; 0: off)
# on the robustness benchmark's conditions, as the catch_guard study flies LQR and
# learning: the nominal actuator and the first 30 drawn from the design's spread, each
# with a valve force the model does not have (uniform +-40 N) and the supply sagged to
# 80 %, through the sensors (the same draws as that study).
#   ros2 run emva_ros sweep pid_catch_guard.yaml
study: pid_catch_guard
base: bench.yaml
cycles: 10
warmup_cycles: 20
seed: 13
grid:
  controller: [pid]
  pid.catch_guard: [0.0, 0.5, 1.0]
  rpm: [3000.0, 6000.0]
  actuator_seed: {range: [-1, 30]}
random:
  samples: 1
  plant.loads.disturbance_force: {uniform: [-40.0, 40.0]}
set:
  sensing: sensors
  fault.supply_scale: 0.8
