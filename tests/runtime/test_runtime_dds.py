"""runtime/dds.py: TDL's Fast DDS discovery profile is applied unless the user chose their own."""

from __future__ import annotations

import xml.etree.ElementTree as ET

from runtime.dds import PROFILE, PROFILE_VARS, use_tdl_discovery


def test_the_profile_is_set_for_fast_dds_when_none_is():
    env = use_tdl_discovery({"PATH": "/bin"})
    assert all(env[v] == str(PROFILE) for v in PROFILE_VARS)
    env = use_tdl_discovery({"RMW_IMPLEMENTATION": "rmw_fastrtps_dynamic_cpp"})
    assert env[PROFILE_VARS[0]] == str(PROFILE)


def test_a_profile_of_the_users_own_or_another_middleware_is_left_alone():
    assert use_tdl_discovery({"FASTRTPS_DEFAULT_PROFILES_FILE": "/mine.xml"}) == {"FASTRTPS_DEFAULT_PROFILES_FILE": "/mine.xml"}
    assert use_tdl_discovery({"FASTDDS_DEFAULT_PROFILES_FILE": "/mine.xml"}) == {"FASTDDS_DEFAULT_PROFILES_FILE": "/mine.xml"}
    assert use_tdl_discovery({"RMW_IMPLEMENTATION": "rmw_cyclonedds_cpp"}) == {"RMW_IMPLEMENTATION": "rmw_cyclonedds_cpp"}


def test_the_profile_is_the_default_one_and_announces_every_second():
    root = ET.parse(PROFILE).getroot()
    ns = {"f": "http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"}
    part = root.find("f:participant", ns)
    assert part is not None and part.get("is_default_profile") == "true"
    lease = part.find("f:rtps/f:builtin/f:discovery_config/f:leaseAnnouncement", ns)
    assert float(lease.find("f:sec", ns).text) + float(lease.find("f:nanosec", ns).text) / 1e9 == 1.0
