# What sets the valve's seating speed: the stem between armature and valve. Table 2's stem
# stiffness k_m = 250 kN/m is compressed 1.6 mm by the 400 N preload, so on a closing the
# valve meets its seat while the armature is still 0.9 mm from its face, at the speed of
# the whole flight; a stiffer stem brings the seat contact toward the face (and shortens
# the armature's stroke, lift + stem compression + lash: 8.70 mm -> 6.35 mm at 2.5 MN/m,
# so the face loads and coil currents fall too). The design is
# changed (design.*), so the controller's model and plans follow it. A steel valve stem
# alone is of the order of 50 MN/m (E A / L: 200 GPa, 6 mm, 0.1 m); the coupling between
# armature rod and valve stem (lash adjuster, collets) is softer. Nominal actuator, 3000 rpm,
# through the sensors; 20 cycles of warm-up, then 10 scored.
study: stem
base: bench.yaml
cycles: 10
warmup_cycles: 20
grid:
  controller: [feedforward, pid, lqr, learning]
  design.mechanics.k_m: [2.5e5, 1.0e6, 2.5e6, 5.0e6]
set:
  actuator_seed: -1
  sensing: sensors
  rpm: 3000.0
