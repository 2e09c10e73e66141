# The scalar metadata of the seed paper (Zhu & Kia, Algorithm 1, line 2):
# trace(P_i^-) of the sender's propagated belief, broadcast so that teammates
# can schedule measurements without asking for the whole belief.
#
# header.stamp    time of the belief the trace belongs to (sim time when replaying)
# header.frame_id the world frame of the belief, normally "map" (REP-105)
std_msgs/Header header

# Robot (agent) id of the sender, 1-based as in the UTIAS datasets.
uint16 agent_id

# trace(P^-) of the sender's covariance over (x [m], y [m], yaw [rad]).
# Mixed units: m^2 + m^2 + rad^2. Must be finite and > 0.
float64 trace

# Metadata variant. "trace" uses only the field above. "position_cov" also
# fills position_cov with the unique entries [Pxx, Pxy, Pyy] (m^2) of the
# 2x2 position block of P^-; empty otherwise.
string variant
float64[] position_cov
