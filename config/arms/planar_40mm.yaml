# Single planar segment of width 40 mm (Section 2, Section 4.2).
# From the paper: length 0.235 m, four McKibben actuators grouped two per side, seven plates
# (base, then every L/6), Table A.5 actuator law.  Assumptions: the two actuators of a side
# sit at y = +/-3.5 mm (one actuator diameter apart); mass 41 g (4/6 of the six-actuator
# spatial arm's 62 g), used by the friction load; gravity acts out of the bending plane.
name: planar_40mm
actuator_law: {type: mckibben}
planar: auto
bend_plane: free     # free: Eqs. 13-15 at every section | fixed: the paper's single plane
channels: [left, right]
segments:
  - length: 0.235
    mass: 0.041
    plates: 7
    pair: {width: 0.040, y: [0.0035, -0.0035], channels: [left, right]}
