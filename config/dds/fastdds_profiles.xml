<?xml version="1.0" encoding="UTF-8"?>
<!--
  Fast DDS profile of the cdpr suite's nodes (cdpr_model.node_main.use_dds_profile points
  FASTRTPS_DEFAULT_PROFILES_FILE / FASTDDS_DEFAULT_PROFILES_FILE here unless they are set).

  A reliable writer knows that a reader has all its samples only from the reader's
  acknowledgement, which the reader sends when the writer's heartbeat arrives: every 3 s by
  default. A node waits for those acknowledgements before it exits (so a recording keeps the
  tail of every stream), which took about 3 s per node. A heartbeat every 0.1 s makes the wait
  about 0.1 s, and a reader that missed samples (a recorder starved of CPU) asks for them again
  within 0.1 s. Only the writers' <times> are set: the QoS policies (reliability, durability,
  history, depth) stay those the nodes ask for.
-->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <data_writer profile_name="cdpr_default_data_writer" is_default_profile="true">
      <times>
        <heartbeatPeriod>
          <sec>0</sec>
          <nanosec>100000000</nanosec>
        </heartbeatPeriod>
      </times>
    </data_writer>
  </profiles>
</dds>
