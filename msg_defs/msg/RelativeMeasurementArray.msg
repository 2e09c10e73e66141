# All relative measurements one observer took at one time step.
# header.stamp is the time of the measurements; header.frame_id is the
# observer's body frame, e.g. "robot1/base_link".
std_msgs/Header header

# Robot id of the observer; every element's observer_id equals it.
uint16 observer_id

RelativeMeasurement[] measurements
