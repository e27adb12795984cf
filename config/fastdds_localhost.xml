<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS profile for vlaskills on one machine (tests, benchmarks, demos): load it with
    export FASTRTPS_DEFAULT_PROFILES_FILE=$PWD/config/fastdds_localhost.xml
  together with ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST and a ROS_DOMAIN_ID of your own.

  - Shared memory with a 16 MiB segment: a 640x480 rgb8 image (921,600 bytes) does not fit
    the default segment, and best-effort subscribers then lose most frames.
  - UDPv4 on 127.0.0.1 only, for discovery and anything shared memory cannot carry;
    the builtin transports (which would use every interface) are off.
  Nothing is sent beyond the loopback.
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>vlaskills_shm</transport_id>
      <type>SHM</type>
      <segment_size>16777216</segment_size>
    </transport_descriptor>
    <transport_descriptor>
      <transport_id>vlaskills_udp_loopback</transport_id>
      <type>UDPv4</type>
      <interfaceWhiteList>
        <address>127.0.0.1</address>
      </interfaceWhiteList>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="vlaskills_localhost" is_default_profile="true">
    <rtps>
      <userTransports>
        <transport_id>vlaskills_shm</transport_id>
        <transport_id>vlaskills_udp_loopback</transport_id>
      </userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
    </rtps>
  </participant>
</profiles>
