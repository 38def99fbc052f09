<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS profile for collab_uav graphs on one machine: a 16 MiB shared-memory segment (the default
  512 KiB makes camera images slow between processes) and a UDP transport bound to loopback only.
  Use: export FASTRTPS_DEFAULT_PROFILES_FILE=$PWD/config/fastdds_shm.xml
  (collab-uav mission sets it for its processes, the test suite for its own; set SUBNET discovery
  and drop this file to fly across machines.)
  Participant lease 4 s, announced every 1 s (Fast DDS defaults: 20 s, 3 s): a process that died
  without leaving (SIGKILL, a crash) is dropped from discovery by every peer within 4 s instead of
  20 s, so no peer's teardown waits on it; four announcements may be missed before a live process
  is dropped, which a loaded machine does not come near (the announcer is a middleware thread).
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
      <builtin>
        <discovery_config>
          <leaseDuration><sec>4</sec><nanosec>0</nanosec></leaseDuration>
          <leaseAnnouncement><sec>1</sec><nanosec>0</nanosec></leaseAnnouncement>
        </discovery_config>
      </builtin>
      <userTransports>
        <transport_id>collab_uav_shm</transport_id>
        <transport_id>collab_uav_udp_loopback</transport_id>
      </userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
    </rtps>
  </participant>
</profiles>
