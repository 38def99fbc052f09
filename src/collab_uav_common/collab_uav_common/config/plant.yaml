# The simulator's physical plant (read through sim.yaml's `plant: {file: plant}`).
# The controllers design their gains from the identified DESIGN model (config/ardrone_model.yaml,
# which `collab-uav gains` checks against the paper's Tables 3-4); the simulated vehicles fly THIS
# plant. Value, source and fit of every field: docs/simulator.md §2.1. Re-fit with
# tests/unit/test_plant.py's fly_step (the full simulation with the paper's controllers).
tilt_acceleration_gain: physical  # m/s^2 per unit tan(tilt): 'physical' = g (a free rigid body
                                  # with its altitude held accelerates at g tan theta)
drag: [0.41, 0.214]               # 1/s, linear drag per unit mass along heading x, y. FITTED to
                                  # the flights' front overshoot only (paper §7.2: 3.8, 3.6 cm)
vertical_speed_gain_scale: 1.075  # x the identified vz DC gain (0.874 m/s per unit). FITTED to
                                  # the flights' front z settling time (8.9 s, no overshoot)
command_delay_s: 0.26             # s, cmd_vel -> firmware transport delay: 4 samples of 0.065 s,
                                  # the AR.Drone Simulink DevKit's (lib/Init.m) value
sensor_delay_s: 0.0               # s, sensor sample -> consumer: motion capture reaches the
                                  # controllers within the period (Qualisys: milliseconds)
