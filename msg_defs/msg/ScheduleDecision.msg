# One measurement-scheduling decision of an agent, for introspection and
# accounting (published on robotN/schedule after each measurement step that
# had teammate candidates).

# header.stamp: time of the measurements; header.frame_id: "map".
std_msgs/Header header

# The deciding robot and its scheduler (dnn, sg, local_exact, metadata, random,
# optimal, all, none).
uint16 agent_id
string scheduler

# Candidates (teammates measured, with fresh metadata), in measurement order,
# their metadata trace(P_j-) [m^2 + rad^2] and the scheduler's merit per
# candidate at the first ranking (predicted or true trace(P_i+); empty if the
# scheduler has none).
uint16[] candidates
float64[] candidate_trace
float64[] merit

# Belief requests sent, teammates applied in order, trace(P_i) after each
# applied update, and trace(P_i) before the teammate updates.
uint16[] requested
uint16[] chosen
float64[] achieved_trace
float64 prior_trace

# Requests that failed and why (timeout, unavailable, rejected_<reason>), and
# measurements the innovation gate rejected.
uint16[] failed
string[] failed_reasons
uint16[] gated

# Communication of this decision: numbers and serialized CDR bytes of the
# metadata read and of the belief requests/responses that delivered a belief;
# overhead_bytes: requests and answers that did not (retries, refusals).
uint32 payload_floats
uint32 payload_bytes
uint32 overhead_bytes

# CPU time of the scheduler's rankings [us]; wall time of the whole step,
# requests included [ms].
float64 sched_cpu_us
float64 step_wall_ms
