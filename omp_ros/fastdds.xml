<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS's participant and writer profiles for every process of a graph
  (omp_ros.processes.dds_profile_env gives them unless the environment names a profile of its
  own).

  The nodes of a graph start within a second or two of each other. By default a participant
  announces itself 5 times 100 ms apart, then every 3 s: one that missed another's first
  announcements waits up to 3 s to discover it, and a graph of nine participants on localhost
  took 3.7 s to connect. Announced 40 times 50 ms apart (its first 2 s), then every 1 s, it
  connects about as soon as the last node is up.

  A reliable writer asks its readers to acknowledge what it sent every heartbeat period (by
  default 3 s): a node's stop waits until its last message (a servo's 0 V) is acknowledged
  (wait_for_all_acked), and it waited out its limit (0.2 s) where one came to be asked only by
  the next heartbeat. Every 20 ms, the stop goes on about as soon as the message is there.
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemaFastDDS">
  <participant profile_name="omp_graph" is_default_profile="true">
    <rtps>
      <builtin>
        <discovery_config>
          <initialAnnouncements>
            <count>40</count>
            <period><sec>0</sec><nanosec>50000000</nanosec></period>
          </initialAnnouncements>
          <leaseAnnouncement><sec>1</sec><nanosec>0</nanosec></leaseAnnouncement>
        </discovery_config>
      </builtin>
    </rtps>
  </participant>
  <data_writer profile_name="omp_graph_writer" is_default_profile="true">
    <times>
      <heartbeatPeriod><sec>0</sec><nanosec>20000000</nanosec></heartbeatPeriod>
    </times>
  </data_writer>
</profiles>
