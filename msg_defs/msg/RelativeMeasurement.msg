# One relative range-bearing measurement taken by an observer robot.
# Bearing convention of the UTIAS MRCLAM datasets (not the seed paper's text):
#   bearing = atan2(y_t - y_o, x_t - x_o) - yaw_o, wrapped to [-pi, pi),
# i.e. the direction of the target in the observer's base_link frame
# (REP-103: x forward, y left, counter-clockwise positive).

# Robot id of the observer (1-based subject number).
uint16 observer_id

# Subject id of the target: a robot id (1..N) or a landmark subject id
# (for MRCLAM, 6..20).
uint16 target_id

# Range to the target [m], > 0.
float64 range

# Bearing to the target [rad], in [-pi, pi).
float64 bearing

# Row-major 2x2 noise covariance of (range [m], bearing [rad]):
# [var_range [m^2], cov [m rad], cov [m rad], var_bearing [rad^2]].
float64[4] covariance
