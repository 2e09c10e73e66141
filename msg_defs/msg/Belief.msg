# A robot's belief: its pose estimate and the error covariance, in the world
# frame "map" (REP-105). Deliberately compact: 3 + 9 numbers for the full
# form, 2 + 3 for the compact form; belief size is what the communication
# claims of the seed paper are about.

# Robot id of the owner (1-based).
uint16 agent_id

# Time the belief refers to [ns since epoch, or sim time].
builtin_interfaces/Time stamp

# Belief form: FULL carries (x, y, yaw) and the 3x3 covariance;
# COMPACT carries (x, y) and the 2x2 position covariance only (all that a
# range-bearing DMV update of a teammate uses).
uint8 FULL=0
uint8 COMPACT=1
uint8 form

# State [x [m], y [m], yaw [rad]] (FULL) or [x [m], y [m]] (COMPACT).
float64[] state

# Covariance of the state above, symmetric positive definite:
# FULL: the 3x3 matrix row-major, 9 entries (units m^2, m rad, rad^2);
# COMPACT: the unique entries [Pxx, Pxy, Pyy] of the 2x2 position block (m^2).
float64[] covariance
