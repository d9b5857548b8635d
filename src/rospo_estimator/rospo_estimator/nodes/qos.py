"""QoS per topic and mode, and why.

lockstep: every topic RELIABLE with a deep queue: the run must be deterministic, so nothing may
  be dropped, and the player paces the graph so queues never fill. TRANSIENT_LOCAL too: a
  reader that matches late (endpoint discovery between hosts can lag the graph view) still
  gets every sample the writer has already sent.
live: inputs and exchange are sensor-like: BEST_EFFORT, shallow. A late sample is worth less
  than the next one, the consensus in running-sum form survives lost exchange messages, and a
  reliable link would let one slow reader stall its writer. Publishers stay RELIABLE, which
  matches both kinds of subscriber (a best-effort writer would not match a reliable reader).
  A deeper queue does not help: an agent that works off a backlog runs late against its
  neighbours, which costs the edges more than a lost sample (100 deep, the end robots' z_i
  never settled at 500 Hz); 100 deep at the bridge alone gave 98.1-99.8 % of the samples
  estimated at 500 Hz over three runs, 10 deep 98.2-99.2 %: no clear gain.
estimate: RELIABLE in both modes, so that a recorder gets every estimate; VOLATILE, since a
  late joiner wants new estimates, not history.
join: RELIABLE and TRANSIENT_LOCAL, one deep: each robot's announcement, once, reaches the
  robots that start after it too.
"""
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

LOCKSTEP_DEPTH = 2000


def publisher_qos(mode: str) -> QoSProfile:
    if mode == "lockstep":
        return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=LOCKSTEP_DEPTH,
                          reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=50, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


def input_qos(mode: str) -> QoSProfile:
    if mode == "lockstep":
        return publisher_qos(mode)
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.VOLATILE)


def estimate_qos() -> QoSProfile:
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=LOCKSTEP_DEPTH,
                      reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)


def join_qos() -> QoSProfile:
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)


JOIN_TOPIC = "/rospo/join"
MODES = ("lockstep", "live")
