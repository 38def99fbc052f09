<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS profile for collab_uav graphs on one machine: a 16 MiB shared-memory segment (the default
  512 KiB makes camera images slow between processes) and a UDP transport bound to loopback only.
  Use: export FASTRTPS_DEFAULT_PROFILES_FILE=$PWD/config/fastdds_shm.xml
  (collab-uav mission sets it for its processes; set SUBNET discovery and drop this file to fly
  across machines.)
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>collab_uav_shm</transport_id>
      <type>SHM</type>
      <segment_size>16777216</segment_size>
    </transport_descriptor>
    <transport_descriptor>
      <transport_id>collab_uav_udp_loopback</transport_id>
      <type>UDPv4</type>
      <interfaceWhiteList>
        <address>127.0.0.1</address>
      </interfaceWhiteList>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="collab_uav_participant" is_default_profile="true">
    <rtps>
      <userTransports>
        <transport_id>collab_uav_shm</transport_id>
        <transport_id>collab_uav_udp_loopback</transport_id>
      </userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
    </rtps>
  </participant>
</profiles>
