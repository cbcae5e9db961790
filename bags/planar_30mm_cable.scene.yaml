# Scene of the bundled planar log (Section 4.2 protocol): a 0.67 N weight on a line from the
# tip over a pulley at the left, level with the undeformed tip (base frame, m).
cables: [{tension: 0.67, anchor: [-0.30, 0.0, 0.235]}]
