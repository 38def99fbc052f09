# Paper section 7.3 (Fig. 7, Table 6): the step of step_y (a unit step of the front UAV's reference
# left (y), relative reference 3.5 m, motion-capture relative state) with the intermediary low-pass
# reference filters on.
#
# The paper does not give the filters' time constants. These were chosen so that, in this simulator,
# each filter lengthens the front UAV's 5 % settling time by what the paper reports for that axis
# (section 7.2 -> 7.3: x 5.4 -> 8.0 s, +2.6 s; y 5.6 -> 10.5 s, +4.9 s; z 8.9 -> 10.0 s, +1.1 s);
# the sweep and its results are in docs/reproduction.md. One filter design serves the three
# experiments, as in the paper. Yaw: no experiment steps the yaw, so its filter is off. The rear
# filters use the same time constants; the relative reference is constant here (3.5 m), so they only
# matter if a relative reference change is added.
description: "Intermediary filters, y axis: unit step of the front reference through the low-pass reference filters, relative reference 3.5 m, motion-capture relative state"
paper: {section: "7.3", table: 6, figure: 7, axis: y}
duration_s: 30.0
seed: 1
mode: lockstep
front_state: mocap
relative_state: mocap
relative_reference_m: [3.5, 0.0, 0.0]
front_reference_filter_tau_s: [2.1, 3.0, 1.0, 0.0]   # x, y, z [s], yaw off
rear_reference_filter_tau_s: [2.1, 3.0, 1.0]         # x, y, z [s]
initial: {airborne: true, height_m: 1.0, yaw_rad: 0.0}
references:
  - {t_s: 0.0, position_m: [1.75, 0.0, 1.0], yaw_rad: 0.0}
  - {t_s: 5.0, position_m: [1.75, 1.0, 1.0], yaw_rad: 0.0}
