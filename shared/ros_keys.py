"""ROS 2 over Zenoh (rmw_zenoh) key expressions and graph tokens: the one place that spells
them. Used by the ros2 bridge (services/ros2) and its tests.

Data of a ROS topic travels on ``<domain>/<topic without leading slash>/<type>/<hash>``:

    topic_key(0, "/scan", "sensor_msgs/msg/LaserScan", "RIHS01_64c1...")
    # -> "0/scan/sensor_msgs::msg::dds_::LaserScan_/RIHS01_64c1..."

with the payload in CDR (rosbags serialises it) and, from rmw_zenoh publishers, an
attachment (:func:`attachment`). ROS 2 tools learn the graph from liveliness tokens
(rmw_zenoh's design document, "Graph Cache"):

    @ros2_lv/<domain>/<zid>/<nid>/<id>/<kind>/<enclave>/<namespace>/<node>
             [/<topic>/<type>/<type hash>/<qos>]

``kind`` NN (node), MP (publisher), MS (subscription), SS / SC (service / client); every
"/" inside a name is written "%" (so the root namespace and enclave are "%"); ``qos`` is
``<reliability>:<durability>:<history>,<depth>:<deadline s>,<ns>:<lifespan s>,<ns>:
<liveliness>,<lease s>,<ns>`` with every field left empty when it is rmw_zenoh's default
(reliable, volatile, keep last, depth 42, no deadline, no lifespan, automatic): a
talker's /chatter publisher (depth 7) has ``::,7:,:,:,,``. An entity's gid (in the
attachment of every sample) is the XXH3-128 hash of its token, low 64 bits first.
"""
from __future__ import annotations

import functools
import struct
from dataclasses import dataclass
from typing import Literal

ADMIN_SPACE = "@ros2_lv"
NO_TYPE_HASH = "TypeHashNotSupported"   # what rmw_zenoh on Humble puts in the hash chunk
ANY = "*"                               # one key chunk, any value

LASER_SCAN = "sensor_msgs/msg/LaserScan"
ODOMETRY = "nav_msgs/msg/Odometry"
TF_MESSAGE = "tf2_msgs/msg/TFMessage"
TWIST = "geometry_msgs/msg/Twist"
POSE_STAMPED = "geometry_msgs/msg/PoseStamped"

EntityKind = Literal["NN", "MP", "MS", "SS", "SC"]


def dds_type_name(msgtype: str) -> str:
    """``pkg/msg/Name`` -> ``pkg::msg::dds_::Name_`` (the type chunk of a key)."""
    pkg, kind, name = msgtype.split("/")
    return f"{pkg}::{kind}::dds_::{name}_"


@functools.lru_cache(maxsize=None)
def type_hash(msgtype: str, distro: str = "jazzy") -> str:
    """The type-hash chunk: ``RIHS01_<sha256>`` (Jazzy and later, from rosbags), or
    ``TypeHashNotSupported`` for Humble."""
    if distro == "humble":
        return NO_TYPE_HASH
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_JAZZY).hash_rihs01(msgtype)


KeyLayout = Literal["rmw_zenoh", "ros2dds"]


def topic_key(domain: int, topic: str, msgtype: str, hash_chunk: str = ANY,
              layout: KeyLayout = "rmw_zenoh", prefix: str = "") -> str:
    """Data key of ``topic`` (``/scan``) of type ``msgtype``; ``hash_chunk`` ANY matches
    every type hash (Humble and Jazzy publishers alike).

    ``layout="ros2dds"``: the key zenoh-bridge-ros2dds routes a DDS topic on,
    ``[<prefix>/]<topic without leading />`` (its ``namespace`` option gives the prefix;
    no domain, type or hash chunks)."""
    name = topic.strip("/")
    if not name or "//" in name or set(name) & set("*$?#"):
        raise ValueError(f"ROS topic name {topic!r} is not valid")
    if layout == "ros2dds":
        pre = prefix.strip("/")
        return f"{pre}/{name}" if pre else name
    return f"{domain}/{name}/{dds_type_name(msgtype)}/{hash_chunk}"


def mangle(name: str) -> str:
    """A ROS name as one key chunk: every "/" becomes "%"."""
    return name.replace("/", "%")


@dataclass(frozen=True)
class QoS:
    """The QoS fields goanav sets; None = the rmw default (left empty in the token).
    reliability 1 reliable / 2 best effort; durability 1 transient local / 2 volatile;
    history 1 keep last / 2 keep all."""

    reliability: int | None = None
    durability: int | None = None
    history: int | None = None
    depth: int | None = None

    def token(self) -> str:
        f = lambda v: "" if v is None else str(v)                      # noqa: E731
        return (f"{f(self.reliability)}:{f(self.durability)}:{f(self.history)},{f(self.depth)}"
                ":,:,:,,")


DEFAULT_QOS = QoS(depth=10)                         # rclcpp's usual: reliable, volatile, 10
SENSOR_QOS = QoS(reliability=2, depth=5)            # rclcpp SensorDataQoS: best effort, 5
STATIC_QOS = QoS(durability=1, depth=1)             # /tf_static: transient local, depth 1


def graph_token(domain: int, zid: str, nid: int, eid: int, kind: EntityKind, node: str,
                namespace: str = "/", enclave: str = "/", topic: str | None = None,
                msgtype: str | None = None, hash_chunk: str | None = None,
                qos: QoS = DEFAULT_QOS) -> str:
    """Liveliness key of one graph entity (see the module doc)."""
    parts = [ADMIN_SPACE, str(domain), zid, str(nid), str(eid), kind, mangle(enclave),
             mangle(namespace), mangle(node)]
    if kind != "NN":
        if topic is None or msgtype is None or hash_chunk is None:
            raise ValueError(f"a {kind} token needs topic, type and type hash")
        parts += [mangle(topic), dds_type_name(msgtype), hash_chunk, qos.token()]
    if any(not p for p in parts):
        raise ValueError(f"empty chunk in graph token {parts!r}")
    return "/".join(parts)


def graph_every(domain: int) -> str:
    """Key expression of every graph token of ``domain``."""
    return f"{ADMIN_SPACE}/{domain}/**"


def attachment(seq: int, stamp_ns: int, gid: bytes) -> bytes:
    """rmw_zenoh's sample attachment (zenoh-ext serialisation): int64 sequence number,
    int64 source time stamp (ns), then the 16-byte publisher gid as a sequence (length
    0x10 first), little endian."""
    if len(gid) != 16:
        raise ValueError("a gid has 16 bytes")
    return struct.pack("<qqB", seq, stamp_ns, 16) + bytes(gid)


def parse_attachment(data: bytes) -> tuple[int, int, bytes]:
    """(sequence number, source time stamp ns, gid) of an rmw_zenoh attachment."""
    if len(data) != 33 or data[16] != 16:
        raise ValueError(f"not an rmw_zenoh attachment ({len(data)} bytes)")
    seq, ns = struct.unpack_from("<qq", data)
    return seq, ns, bytes(data[17:])


def gid_of(token: str) -> bytes:
    """The 16-byte gid of the entity of graph token ``token``, as rmw_zenoh makes it:
    XXH3-128 of the token, low 64 bits then high 64 bits, little endian."""
    import xxhash

    return xxhash.xxh3_128_intdigest(token.encode()).to_bytes(16, "little")


def bus_topic(key: str, msgtype: str, block: bool = False):
    """A :class:`shared.topics.Topic` carrying raw CDR on the ROS data key ``key`` (for the
    Bus: counters per key, health; never decoded as msgpack)."""
    from pydantic import BaseModel

    from .topics import Topic

    if "{" in key or "}" in key:
        raise ValueError(f"ROS key {key!r} has braces")
    return Topic(f"ros2:{msgtype}", key, BaseModel, congestion="block" if block else "drop",
                 priority="real_time" if block else "data", express=block,
                 doc=f"ROS 2 {msgtype} (CDR) over rmw_zenoh")
