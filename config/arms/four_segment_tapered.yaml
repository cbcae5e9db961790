# Four-segment planar arm of Section 5 (Fig. 12), widths 50-40-30-20 mm base to tip.
# From the paper: four segments of 0.125 m (0.5 m total), four actuators per segment.
# Assumptions: actuators two per side at y = +/-3.5 mm, four plates per segment, mass
# neglected (the paper's workspace analysis is in an obstacle-free plane).
name: four_segment_tapered
actuator_law: {type: mckibben}
planar: auto
bend_plane: free     # free: Eqs. 13-15 at every section | fixed: the paper's single plane
channels: [s1_left, s1_right, s2_left, s2_right, s3_left, s3_right, s4_left, s4_right]
segments:
  - length: 0.125
    mass: 0.0
    plates: 4
    pair: {width: 0.050, y: [0.0035, -0.0035], channels: [s1_left, s1_right]}
  - length: 0.125
    mass: 0.0
    plates: 4
    pair: {width: 0.040, y: [0.0035, -0.0035], channels: [s2_left, s2_right]}
  - length: 0.125
    mass: 0.0
    plates: 4
    pair: {width: 0.030, y: [0.0035, -0.0035], channels: [s3_left, s3_right]}
  - length: 0.125
    mass: 0.0
    plates: 4
    pair: {width: 0.020, y: [0.0035, -0.0035], channels: [s4_left, s4_right]}
