<?xml version="1.0" encoding="UTF-8"?>
<!--
  Fast DDS profile for dmv_sched (rmw_fastrtps_cpp, ROS 2 Jazzy).

  The only change from the defaults: reliable writers announce what they sent every
  50 ms instead of every 3 s. A reliable reader repairs a lost sample only after the
  writer's next heartbeat, and delivers later samples in order behind it; with the
  default period one lost measurement sample stalls that stream for up to 3 s while
  odometry keeps flowing, and the agent then sees the measurements as late. ROS QoS
  (reliability, history, depth) still comes from the code; this only sets timing.

  Readers: Fast DDS caps a reader's history at its resource limits (default max_samples
  5000), whatever history depth the ROS QoS asks for, and rmw_fastrtps does not raise them
  with the depth. A reader more than 5000 samples behind (the evaluator reading the five
  robots' ground truth of a 5x replay on a loaded machine) refuses the rest until the writer
  repairs them, and what the writer has not repaired when it goes away is lost (measured,
  bench/repro_stream_loss.py: 5467 of 10000 with the cap, 9553 without). So the default
  reader profile allows the deepest ROS history the package asks for (STREAM_QOS: 20000).

  Use:  export FASTRTPS_DEFAULT_PROFILES_FILE=<prefix>/share/dmv_sched/config/fastdds.xml
  (`dmv-sched team` sets it for its processes unless it is set already.)
-->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <data_writer profile_name="dmv_sched_default_writer" is_default_profile="true">
      <times>
        <heartbeatPeriod>
          <sec>0</sec>
          <nanosec>50000000</nanosec>
        </heartbeatPeriod>
      </times>
    </data_writer>
    <data_reader profile_name="dmv_sched_default_reader" is_default_profile="true">
      <topic>
        <resourceLimitsQos>
          <max_samples>20000</max_samples>
          <max_instances>1</max_instances>
          <max_samples_per_instance>20000</max_samples_per_instance>
          <allocated_samples>100</allocated_samples>
        </resourceLimitsQos>
      </topic>
    </data_reader>
  </profiles>
</dds>
