"""nodes/wire.py against rclpy's own CDR: every field read back as rclpy wrote it, and rclpy
reads back what wire.py wrote, over random values, sequence lengths and frame ids."""
import math
import random
import struct

import pytest
from geometry_msgs.msg import PoseStamped, TwistStamped, WrenchStamped
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import JointState

from rospo_msgs.msg import Exchange, LoadEstimate

from rospo_estimator.core.messages import Estimate, ExchangeMessage
from rospo_estimator.nodes import convert, wire

EXCHANGE_FIELDS = ["agent_id", "sample", "degree", "velocity", "centroid", "omega", "edge_ids", "edge_z", "flow",
                   "team_age", "converged_age", "departed_ids", "departed_z", "com", "com_std", "com_age",
                   "com_source", "com_session", "edge_lag",
                   "team_angle", "kept_ids", "leader", "team_size", "tree_parent", "tree_depth", "tree_up_count",
                   "tree", "tree_through"]


def _same(a, b) -> bool:
    if isinstance(a, (tuple, list)) or hasattr(a, "__len__"):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    return a == b or (math.isnan(a) and math.isnan(b))


def _random_exchange(r: random.Random) -> Exchange:
    e = Exchange()
    e.header.frame_id = r.choice(["world", "", "w", "worl", "abcdefgh", "ünï"])
    e.header.stamp.sec, e.header.stamp.nanosec = r.randrange(2 ** 31), r.randrange(10 ** 9)
    e.agent_id, e.sample, e.degree = r.randrange(2 ** 32), r.randrange(2 ** 64), r.randrange(12)
    e.velocity, e.centroid = [r.gauss(0, 1), r.gauss(0, 1)], [r.gauss(0, 1), math.nan]
    e.omega = r.choice([r.gauss(0, 1), math.nan, math.inf])
    k = r.randrange(5)
    e.edge_ids = [r.randrange(2 ** 32) for _ in range(k)]
    e.edge_z = [r.gauss(0, 1) for _ in range(2 * k)]
    e.flow = [r.gauss(0, 1) for _ in range(r.randrange(16))]
    e.team_age, e.converged_age = r.randrange(2 ** 32), r.randrange(2 ** 32)
    d = r.randrange(3)
    e.departed_ids = [r.randrange(99) for _ in range(d)]
    e.departed_z = [r.gauss(0, 1) for _ in range(2 * d)]
    e.com, e.com_std = [r.gauss(0, 1), r.gauss(0, 1)], r.random()
    e.com_age, e.com_source = r.randrange(2 ** 32), r.randrange(2 ** 32)
    e.com_session = r.randrange(-2 ** 63, 2 ** 63)
    e.edge_lag = [r.randrange(40) for _ in range(r.randrange(5))]
    e.team_angle = r.gauss(0, 100)
    e.kept_ids = [r.randrange(1, 13) for _ in range(r.randrange(3))]
    e.leader = r.randrange(13)
    e.team_size = r.randrange(2 ** 32)
    e.tree_parent, e.tree_depth = r.randrange(13), r.choice([0, 3, 255])
    e.tree_through = r.randrange(-2 ** 63, 2 ** 63)
    e.tree_up_count = r.randrange(4)
    e.tree = [r.gauss(0, 10) for _ in range(5 * (e.tree_up_count + r.randrange(4)))]
    return e


@pytest.mark.parametrize("passes", [1, 2])
def test_exchange_bytes_read_as_rclpy_wrote_them_and_back(passes):
    """Twice over the same messages too: the second pass reads with the shapes the first one
    kept per size (one struct for the whole message), many of them at a size that another
    shape has too, where the counts in the bytes must send the read back to the long way."""
    r = random.Random(5)
    messages = [_random_exchange(r) for _ in range(300)]
    sizes = {}
    for msg in messages:
        sizes.setdefault(len(serialize_message(msg)), set()).add(tuple(
            len(getattr(msg, name)) for name in ("edge_ids", "flow", "departed_ids", "edge_lag", "kept_ids")))
    assert any(len(shapes) > 1 for shapes in sizes.values())        # shapes do collide by size
    for msg in messages * passes:
        values = wire.EXCHANGE.decode(serialize_message(msg))
        assert values[0] == msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        assert values[1] == msg.header.frame_id
        for name, got in zip(EXCHANGE_FIELDS, values[2:]):
            assert _same(got, getattr(msg, name)), name
        back = deserialize_message(wire.EXCHANGE.encode(values), Exchange)
        for name in EXCHANGE_FIELDS + ["header"]:
            if name == "header":
                assert back.header == msg.header
            else:
                assert _same(getattr(back, name), getattr(msg, name)), name


def test_the_core_messages_survive_the_wire():
    m = ExchangeMessage(agent_id=3, sample=17, stamp_ns=1_700_000_000_123_456_789, degree=2, velocity=(0.1, -0.2),
                        centroid=(0.3, math.nan), omega=0.5, edge_ids=(2, 4), edge_z=(1.0, 2.0, 3.0, math.nan),
                        flow=tuple(0.5 * i for i in range(12)), team_age=9, converged_age=1, departed_ids=(4,),
                        departed_z=(0.1, 0.2), com=(0.01, -0.02), com_std=0.003, com_age=5, com_source=2,
                        com_session=-12345, edge_lag=(1, 3), team_angle=-1234.5, kept_ids=(7,), leader=2,
                        team_size=5, tree_parent=2, tree_depth=1, tree_up_count=2,
                        tree=(-20e6, 1.0, 2.0, 3.0, 1.0, -10e6, 1.5, -2.5, 0.125, 2.0, -40e6, 0.5, 0.25, 1.0, 5.0),
                        tree_through=1_700_000_000_113_456_789)
    got = convert.exchange_from_raw(convert.exchange_bytes(m))
    assert all(_same(getattr(got, f), getattr(m, f)) for f in EXCHANGE_FIELDS + ["stamp_ns"])
    assert type(got.velocity) is tuple and type(got.edge_ids) is tuple
    via_rclpy = convert.exchange_from_ros(deserialize_message(convert.exchange_bytes(m), Exchange))
    assert all(_same(getattr(via_rclpy, f), getattr(m, f)) for f in EXCHANGE_FIELDS + ["stamp_ns"])

    e = Estimate(agent_id=2, sample=99, stamp_ns=5_000_000_001, mass=5.35, inertia=0.61, z_i=(0.2, -0.1),
                 z_c=(0.01, 0.02), omega=0.7, v_c=(0.03, -0.04), stages_ready=2047, rejected_samples=1,
                 rejected_messages=2, mass_std=0.1, inertia_std=math.nan, z_c_std=0.002, converged=7, identified=3,
                 friction=(1.5, 0.0), rotational_friction=(math.nan, 0.2), z_norm2_sum=0.4, team_converged_age=11,
                 missed_samples=3, lost_messages=4, late_messages=5, stale_neighbors=1, z_i_std=0.001,
                 team_size=6)
    raw = convert.estimate_bytes(e)
    assert convert.estimate_head_from_raw(raw) == (e.stamp_ns, e.agent_id, e.sample)
    for got in (convert.estimate_from_raw(raw), convert.estimate_from_ros(deserialize_message(raw, LoadEstimate))):
        for f in ("agent_id", "sample", "stamp_ns", "mass", "inertia", "z_i", "z_c", "omega", "v_c", "stages_ready",
                  "rejected_samples", "rejected_messages", "mass_std", "inertia_std", "z_c_std", "converged",
                  "identified", "friction", "rotational_friction", "z_norm2_sum", "team_converged_age",
                  "missed_samples", "lost_messages", "late_messages", "stale_neighbors", "z_i_std",
                  "team_size"):
            assert _same(getattr(got, f), getattr(e, f)), f


def test_inputs_read_as_rclpy_wrote_them():
    r = random.Random(7)
    for _ in range(100):
        t = TwistStamped()
        t.header.frame_id = r.choice(["world", "", "mocap_frame"])
        t.header.stamp.sec, t.header.stamp.nanosec = r.randrange(2 ** 31), r.randrange(10 ** 9)
        t.twist.linear.x, t.twist.linear.y = r.gauss(0, 1), r.gauss(0, 1)
        stamp = t.header.stamp.sec * 1_000_000_000 + t.header.stamp.nanosec
        assert convert.twist_from_raw(serialize_message(t)) == (stamp, t.twist.linear.x, t.twist.linear.y)
        w = WrenchStamped()
        w.header = t.header
        w.wrench.force.x, w.wrench.force.y, w.wrench.torque.z = r.gauss(0, 1), r.gauss(0, 1), r.gauss(0, 1)
        assert convert.wrench_from_raw(serialize_message(w)) == (stamp, w.wrench.force.x, w.wrench.force.y,
                                                                  w.wrench.torque.z)
        p = PoseStamped()
        p.header = t.header
        p.pose.orientation.z, p.pose.orientation.w = r.random(), r.random()
        assert convert.pose_from_raw(serialize_message(p)) == (stamp, (0.0, 0.0, p.pose.orientation.z,
                                                                       p.pose.orientation.w))
        j = JointState()
        j.header = t.header
        k = r.randrange(9)
        j.name = ["n" * r.randrange(11) for _ in range(k)]
        j.position = [r.gauss(0, 1) for _ in range(r.randrange(9))]
        j.velocity = [r.gauss(0, 1) for _ in range(k)]
        j.effort = [1.0] * r.randrange(3)
        got = convert.joint_state_from_raw(serialize_message(j))
        assert got == (stamp, tuple(j.name), tuple(j.position), tuple(j.velocity))
        back = deserialize_message(wire.JOINT_STATE.encode(wire.JOINT_STATE.decode(serialize_message(j))), JointState)
        assert list(back.name) == list(j.name) and list(back.effort) == list(j.effort)

    for stamp, vx, vy in ((0, 0.0, 0.0), (123_456_789_012, -1.5, 2.5)):
        assert convert.twist_from_raw(convert.twist_bytes(stamp, vx, vy)) == (stamp, vx, vy)
        back = deserialize_message(convert.wrench_bytes(stamp, vx, vy, 0.25), WrenchStamped)
        assert (back.wrench.force.x, back.wrench.force.y, back.wrench.torque.z, back.header.frame_id) == (
            vx, vy, 0.25, "world")


def test_big_endian_bytes_go_through_rclpy_and_garbage_is_not_read():
    # A TwistStamped in big-endian CDR (encapsulation 0x0000), as another host's writer may send.
    big = (b"\x00\x00\x00\x00" + struct.pack(">iII", 12, 34, 6) + b"world\x00" + b"\x00" * 6
           + struct.pack(">6d", 1.25, -2.5, 0.0, 0.0, 0.0, 0.0))
    assert wire.TWIST_STAMPED.decode(big) is None
    assert convert.twist_from_raw(big) == (12_000_000_034, 1.25, -2.5)
    assert wire.TWIST_STAMPED.decode(b"\x00\x01\x00\x00" + bytes(10)) is None
    assert wire.EXCHANGE.decode(b"\x00\x01") is None
    with pytest.raises(Exception):
        convert.twist_from_raw(b"\x00\x01\x00\x00" + bytes(10))


def test_a_batch_of_recorded_messages_reads_as_rclpy_wrote_it_and_back():
    """The player's RecordedBatch: the topics and each message's bytes come back whole, from
    rclpy's CDR and into it, whatever the lengths (alignment after odd-length topics and parts);
    counts that disagree, or truncated bytes, are not read."""
    from rospo_msgs.msg import RecordedBatch
    r = random.Random(7)
    for _ in range(200):
        k = r.randrange(6)
        topics = ["/" + "x" * r.randrange(12) for _ in range(k)]
        parts = [bytes(r.randrange(256) for _ in range(r.randrange(60))) for _ in range(k)]
        m = RecordedBatch()
        m.topics, m.data = topics, b"".join(parts)
        m.ends = [sum(len(p) for p in parts[:i + 1]) for i in range(k)]
        assert wire.batch_parts(serialize_message(m)) == list(zip(topics, parts))
        back = deserialize_message(wire.batch_bytes(topics, parts), RecordedBatch)
        assert list(back.topics) == topics and bytes(back.data) == b"".join(parts) and list(back.ends) == list(m.ends)
    good = wire.batch_bytes(["/a", "/b"], [b"abc", b"de"])
    assert wire.batch_parts(good) == [("/a", b"abc"), ("/b", b"de")]
    assert wire.batch_parts(good[:-1]) is None                       # a byte short
    assert wire.batch_parts(good + b"x") is None                     # one too many
    assert wire.batch_parts(b"\x00\x00" + good[2:]) is None          # big-endian
    assert wire.batch_parts(wire.batch_bytes(["/a"], [b"abc", b"de"])) is None   # two parts, one topic
    assert wire.batch_parts(b"\x00\x01\x00\x00\xff\xff") is None
