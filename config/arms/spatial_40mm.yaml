# Single-segment spatial arm (Section 4.4, Fig. 1/9/10): 40 mm diameter.
# From the paper: six actuators evenly on the circle, 0.235 m long, 62 g, tested upright.
# Conventions: actuator k at (k - 1) * 60 deg counter-clockwise about +z from +x on a 20 mm
# radius, channels a1..a6.  Assumptions: seven plates; mass spread uniformly.
name: spatial_40mm
actuator_law: {type: mckibben}
planar: false
bend_plane: free     # free: Eqs. 13-15 at every section | fixed: the paper's single plane
segments:
  - length: 0.235
    mass: 0.062
    plates: 7
    ring: {radius: 0.020, count: 6, channels: [a1, a2, a3, a4, a5, a6], start_deg: 0.0}
