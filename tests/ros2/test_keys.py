"""rmw_zenoh key layout, graph tokens, gids and attachments against values rmw_zenoh
itself produced (its design document and a captured ROS 2 Jazzy talker)."""
from __future__ import annotations

import pytest

from shared import ros_keys as rk

CHATTER_HASH = "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18"
# rmw_zenoh's design document, "Graph Cache"
DESIGN_NODE = "@ros2_lv/0/aac3178e146ba6f1fc6e6a4085e77f21/0/0/NN/%/%/listener"
DESIGN_PUB = ("@ros2_lv/0/8b20917502ee955ac4476e0266340d5c/0/10/MP/%/%/talker/%chatter/"
              f"std_msgs::msg::dds_::String_/{CHATTER_HASH}/::,7:,:,:,,")
# a Jazzy talker (rmw_zenoh_cpp 0.2.13) on domain 87 and the gid in its samples' attachment
TALKER = ("@ros2_lv/87/78cf7f7f723020cd89f943acf3eb2710/0/11/MP/%/%/talker/%chatter/"
          f"std_msgs::msg::dds_::String_/{CHATTER_HASH}/::,7:,:,:,,")
TALKER_GID = bytes([0x31, 0xb1, 0xbb, 0x10, 0xe2, 0xfd, 0xa6, 0x8e,
                    0x3b, 0x70, 0x18, 0xe2, 0x16, 0x54, 0x07, 0x48])


def test_data_keys_follow_the_rmw_zenoh_layout():
    h = rk.type_hash(rk.LASER_SCAN)
    assert rk.topic_key(0, "/scan", rk.LASER_SCAN, h) == (
        "0/scan/sensor_msgs::msg::dds_::LaserScan_/"
        "RIHS01_64c191398013af96509d518dac71d5164f9382553fce5c1f8cca5be7924bd828")
    assert rk.topic_key(3, "/robot1/cmd_vel", rk.TWIST) == (
        "3/robot1/cmd_vel/geometry_msgs::msg::dds_::Twist_/*")
    assert rk.type_hash(rk.TWIST, "humble") == "TypeHashNotSupported"
    with pytest.raises(ValueError):
        rk.topic_key(0, "/", rk.TWIST)


def test_graph_tokens_match_rmw_zenoh():
    assert rk.graph_token(0, "aac3178e146ba6f1fc6e6a4085e77f21", 0, 0, "NN",
                          node="listener") == DESIGN_NODE
    assert rk.graph_token(0, "8b20917502ee955ac4476e0266340d5c", 0, 10, "MP", node="talker",
                          topic="/chatter", msgtype="std_msgs/msg/String",
                          hash_chunk=rk.type_hash("std_msgs/msg/String"),
                          qos=rk.QoS(depth=7)) == DESIGN_PUB
    assert rk.QoS(reliability=2, durability=1, depth=5).token() == "2:1:,5:,:,:,,"
    ns = rk.graph_token(0, "z", 0, 0, "NN", node="n", namespace="/robot/ns")
    assert ns.endswith("/NN/%/%robot%ns/n")
    with pytest.raises(ValueError):
        rk.graph_token(0, "z", 0, 1, "MP", node="n")        # a publisher needs its topic


def test_gid_and_attachment_are_rmw_zenohs():
    assert rk.gid_of(TALKER) == TALKER_GID
    att = rk.attachment(5, 1_700_000_000_123_456_789, TALKER_GID)
    assert len(att) == 33 and att[:8] == (5).to_bytes(8, "little") and att[16] == 16
    assert rk.parse_attachment(att) == (5, 1_700_000_000_123_456_789, TALKER_GID)
    with pytest.raises(ValueError):
        rk.parse_attachment(att[:-1])


def test_zenoh_bridge_ros2dds_layout():
    assert rk.topic_key(0, "/scan", rk.LASER_SCAN, layout="ros2dds") == "scan"
    assert rk.topic_key(0, "/cmd_vel", rk.TWIST, layout="ros2dds", prefix="/bot1") == "bot1/cmd_vel"
