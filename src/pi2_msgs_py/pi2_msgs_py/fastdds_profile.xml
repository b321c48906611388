<?xml version="1.0" encoding="UTF-8" ?>
<!-- The Fast DDS participant defaults of this project's nodes (pi2_msgs_py.ros_io.run_node sets
     FASTRTPS_DEFAULT_PROFILES_FILE to this file unless it is set already).  Only the lease
     changes: a participant that stops announcing itself (a node killed with SIGKILL, a robot
     host that lost power) is dropped after 6 s instead of Fast DDS's 20 s, so that reliable
     writers stop waiting for its acknowledgements sooner.  It announces itself every second. -->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <participant profile_name="pi2_participant" is_default_profile="true">
    <rtps>
      <builtin>
        <discovery_config>
          <leaseDuration><sec>6</sec></leaseDuration>
          <leaseAnnouncement><sec>1</sec></leaseAnnouncement>
        </discovery_config>
      </builtin>
    </rtps>
  </participant>
</profiles>
