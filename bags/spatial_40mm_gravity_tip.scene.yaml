# Scene of the bundled spatial log (Section 4.4): upright arm, own weight (62 g, in the arm
# file) under gravity; the 0.29 N tip weight is recorded on /tip_wrench.
gravity: [0.0, 0.0, -9.81]
