<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS profile for ROS 2 tools and nodes (rmw_fastrtps) on the same host as valve_sim:
  UDP on the loopback interface only, so they advertise only 127.0.0.1 and valve_sim
  (rustdds) sends them datagrams sized for loopback (MTU 65536) instead of splitting larger
  samples into DATA_FRAGs. rustdds 0.15.1 writes every DATA_FRAG of a service reply malformed
  and Fast DDS drops it (docs/upstream-rustdds-datafrag.md), so without this
  `ros2 param dump /valve_sim` (every parameter in one reply) times out when the host's network
  MTU is 1500 or less.

    export FASTDDS_DEFAULT_PROFILES_FILE=$PWD/launch_configs/fastdds_localhost.xml
    ros2 param dump /valve_sim

  Only for a ROS graph that lives on one machine: other hosts cannot reach these participants.
-->
<dds xmlns="http://www.eprosima.com">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>valve_sim_udp_loopback</transport_id>
        <type>UDPv4</type>
        <interfaces>
          <allowlist>
            <interface name="127.0.0.1"/>
          </allowlist>
        </interfaces>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="valve_sim_localhost" is_default_profile="true">
      <rtps>
        <userTransports>
          <transport_id>valve_sim_udp_loopback</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
      </rtps>
    </participant>
  </profiles>
</dds>
