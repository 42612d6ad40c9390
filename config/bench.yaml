# Defaults of `ros2 run emva_ros bench` (command-line options override them).
parameters: nodes.yaml   # the nodes' ROS parameters (bare names: share/emva_ros/config)
plant: paper.yaml        # the actuator design: the plant, the reference and the controller's model
actuator_seed: -1        # -1: the design's nominal actuator; else an instance of its spread
sensing: sensors         # sensors (the controller's observer) or oracle (the true state)
rpm: 3000.0              # engine speed [rpm]
cycles: 20               # four-stroke cycles to run (720 crank deg each)
controller: pid          # open_loop, feedforward, pid, lqr or learning
out: runs                # results go to <out>/<run name>/ (bag/, summary.json)
real_time_factor: 0.0    # 0: as fast as possible; 1: real time
recorder: node           # the logger: node (in the bench's process) or process (its own)
