# Two-segment planar arm (Section 4.3, Fig. 2/8): 60 mm base segment + 30 mm tip segment.
# From the paper: 0.235 m per segment (0.47 m total), 120 g total mass, both segments driven
# in the same direction in the experiments.  Assumptions: mass split evenly between the
# segments and spread uniformly; seven plates per segment; actuators two per side at
# y = +/-3.5 mm.
name: planar_two_segment
actuator_law: {type: mckibben}
planar: auto
bend_plane: free     # free: Eqs. 13-15 at every section | fixed: the paper's single plane
channels: [base_left, base_right, tip_left, tip_right]
segments:
  - length: 0.235
    mass: 0.060
    plates: 7
    pair: {width: 0.060, y: [0.0035, -0.0035], channels: [base_left, base_right]}
  - length: 0.235
    mass: 0.060
    plates: 7
    pair: {width: 0.030, y: [0.0035, -0.0035], channels: [tip_left, tip_right]}
