<?xml version="1.0" encoding="UTF-8"?>
<!--
  Fast DDS profile for dmv_sched (rmw_fastrtps_cpp, ROS 2 Jazzy).

  The only change from the defaults: reliable writers announce what they sent every
  50 ms instead of every 3 s. A reliable reader repairs a lost sample only after the
  writer's next heartbeat, and delivers later samples in order behind it; with the
  default period one lost measurement sample stalls that stream for up to 3 s while
  odometry keeps flowing, and the agent then sees the measurements as late. ROS QoS
  (reliability, history, depth) still comes from the code; this only sets timing.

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
  </profiles>
</dds>
