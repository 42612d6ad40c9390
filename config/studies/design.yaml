# A design study: the springs' rate and preload (the design, so the controller's model
# follows), PID and learning on the nominal actuator of each design at 3000 rpm.
study: design
base: bench.yaml
cycles: 10
warmup_cycles: 10
grid:
  controller: [pid, learning]
  design.mechanics.k_u: {linspace: [6.0e4, 9.0e4, 3]}
  design.mechanics.k_l: {linspace: [6.0e4, 9.0e4, 3]}
  design.mechanics.preload_force: [400.0, 450.0, 500.0]
set:
  actuator_seed: -1
  rpm: 3000.0
