# The actuator's envelope on the robustness grid: which of its points can be caught at all?
# The open loop with the largest current the supply drives, from the release command on
# (catch_current above the supply's limit, catch_delay 0), on the true state: the most
# pull the catching coil can give, and the earliest. A point where it fails a catch is one
# no law can catch by pulling harder or sooner. The same grid and draws as robustness.yaml
# (draws are paired: the same seed, rpm and actuator give the same force).
study: envelope
base: bench.yaml
cycles: 10
warmup_cycles: 20
seed: 13
grid:
  rpm: [3000.0, 6000.0]
  actuator_seed: {range: [-1, 100]}
random:
  samples: 1
  plant.loads.disturbance_force: {uniform: [-40.0, 40.0]}
set:
  controller: open_loop
  sensing: oracle
  fault.supply_scale: 0.8
  catch_current: 68.0
  catch_delay: 0.0
