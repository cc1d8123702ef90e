<?xml version="1.0" encoding="UTF-8" ?>
<!-- TDL's default Fast DDS participant profile (runtime/dds.py applies it unless you set your own
     FASTRTPS_DEFAULT_PROFILES_FILE / FASTDDS_DEFAULT_PROFILES_FILE).

     Why: a participant that joins (a robot, `tdl mission status`, the web server) learns of the ones
     already running only at their next periodic announcement, which Fast DDS sends every 3 s by
     default: measured here, a new subscriber waited 0 to 3.2 s for its first message from robots that
     were already up. Announcing every second bounds that at about 0.9 s (measured: 0.01 to 0.86 s).
     The cost is one small discovery message a second per participant and peer. -->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <participant profile_name="tdl_participant" is_default_profile="true">
    <rtps>
      <builtin>
        <discovery_config>
          <leaseAnnouncement>
            <sec>1</sec>
            <nanosec>0</nanosec>
          </leaseAnnouncement>
        </discovery_config>
      </builtin>
    </rtps>
  </participant>
</profiles>
