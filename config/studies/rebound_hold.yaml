# The rebound hold (`hold.rebound`, 0.85 by default): while a held armature rebounds off its face,
# the holding flux is kept where it is (at least this fraction of the hold flux) instead
# of being raised at full voltage, which pumps the rebound. Each law with it off and at
# 0.85, at 3000 and 6000 rpm, on the nominal actuator and the first 12 drawn from the
# design's spread, through the sensors (the same draws for every law and setting). The
# figure it is for: the re-contact speed (the hardest contact with the face after the
# first); the failed catches and landings say what it costs.
#   ros2 run emva_ros sweep rebound_hold.yaml
study: rebound_hold
base: bench.yaml
cycles: 10
warmup_cycles: 20
grid:
  controller: [open_loop, feedforward, pid, lqr, learning]
  hold.rebound: [0.0, 0.85]
  rpm: [3000.0, 6000.0]
  actuator_seed: {range: [-1, 12]}
set:
  sensing: sensors
