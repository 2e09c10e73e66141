# A batch of transforms (the public definition of tf2_msgs/msg/TFMessage, ROS 2 Jazzy).
geometry_msgs/TransformStamped[] transforms
