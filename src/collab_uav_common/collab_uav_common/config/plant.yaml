# The simulator's physical plant (read through sim.yaml's `plant: {file: plant}`).
# The controllers design their gains from the identified DESIGN model (config/ardrone_model.yaml,
# which `collab-uav gains` checks against the paper's Tables 3-4); the simulated vehicles fly THIS
# plant. Value, source and fit of every field: docs/simulator.md §2.1. Re-fit with
# tests/unit/test_plant.py's fly_step (the full simulation with the paper's controllers).
tilt_acceleration_gain: physical  # m/s^2 per unit tan(tilt): 'physical' = g (a free rigid body
                                  # with its altitude held accelerates at g tan theta)
drag: [0.425, 0.182]              # 1/s, linear drag per unit mass along heading x, y. FITTED to
                                  # the flights' front overshoot only (paper §7.2: 3.8, 3.6 cm)
vertical_speed_gain_scale: 1.075  # x the identified vz DC gain (0.874 m/s per unit). FITTED to
                                  # the flights' front z settling time (8.9 s, no overshoot)
command_delay_s: 0.26             # s, cmd_vel -> firmware transport delay: 4 samples of 0.065 s,
                                  # the AR.Drone Simulink DevKit's (lib/Init.m) value
sensor_delay_s: 0.0               # s, sensor sample -> consumer: motion capture reaches the
                                  # controllers within the period (Qualisys: milliseconds)

# Disturbances the paper names (§7.2, §7.4). Each is off here and switched on per scenario
# (`sim: {plant: {<name>: {enabled: true}}}`); the paper scenarios switch on what an indoor
# flight has. Strengths come from the sources in docs/simulator.md §2.2, not from the tables.
turbulence:                       # Dryden, MIL-F-8785C / MIL-HDBK-1797 low-altitude form
  enabled: false                  # off indoors: the paper flew in a motion-capture arena
  wind_speed_20ft_mps: 7.7        # W20, m/s: 'light' turbulence (15 kt, MIL-F-8785C)
  airspeed_mps: 1.0               # m/s, V of the frozen-turbulence scales L/V (floor for hover)
downwash:                         # each UAV's rotor wake on the load below it (momentum theory)
  enabled: false
  rotor_disk_area: 0.126          # m^2, 4 rotors of 0.1 m radius (AR.Drone 2.0 propellers)
  drag_coefficient: 1.2           # circular cylinder, subcritical Reynolds number
  wake_width: 0.5                 # m, rod length inside one UAV's wake (its rotor span)
ultrasound_crosstalk:             # another UAV's burst taken for the own echo (any burst rate)
  enabled: false
  speed_of_sound_mps: 343.0       # m/s at 20 C
