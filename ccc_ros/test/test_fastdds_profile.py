"""The Fast DDS profile a run gives its processes (launch.dds): its heartbeat, and the user's own file wins."""
from __future__ import annotations

import xml.etree.ElementTree as ET

import pytest

from ccc_ros.launch import dds

NS = {"p": "http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"}


def test_the_default_writer_sends_its_heartbeat_within_executions_stale_time(tmp_path):
    env = dds.fastdds_profile_env(tmp_path, environ={})
    path = tmp_path / dds.FASTDDS_PROFILE_FILE
    # Fast DDS 2.x and 3.x read different variables; both name the one file
    assert env == {k: str(path) for k in dds.PROFILE_ENV_VARS}
    writer = ET.parse(path).getroot().find("p:data_writer", NS)
    assert writer.get("is_default_profile") == "true"
    period = writer.find("p:times/p:heartbeatPeriod", NS)
    seconds = int(period.find("p:sec", NS).text) + int(period.find("p:nanosec", NS).text) * 1e-9
    # execution falls back on a plan older than 0.3 s; a stalled reader's repair waits one heartbeat
    assert seconds == pytest.approx(dds.HEARTBEAT_PERIOD_S) and seconds < 0.3


def test_a_period_of_whole_seconds_splits_into_sec_and_nanosec():
    root = ET.fromstring(dds.fastdds_profile_xml(1.25))
    period = root.find("p:data_writer/p:times/p:heartbeatPeriod", NS)
    assert (period.find("p:sec", NS).text, period.find("p:nanosec", NS).text) == ("1", "250000000")


@pytest.mark.parametrize("var", dds.PROFILE_ENV_VARS)
def test_a_profile_file_the_user_exported_is_used_as_it_is(tmp_path, var):
    assert dds.fastdds_profile_env(tmp_path, environ={var: "/etc/mine.xml"}) == {}
    assert not (tmp_path / dds.FASTDDS_PROFILE_FILE).exists()


@pytest.mark.parametrize("bad", [0.0, -0.1, float("nan"), float("inf")])
def test_a_heartbeat_period_that_is_not_positive_and_finite_is_refused(bad):
    with pytest.raises(ValueError, match="heartbeat period"):
        dds.fastdds_profile_xml(bad)
