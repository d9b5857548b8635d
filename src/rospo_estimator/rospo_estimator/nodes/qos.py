"""QoS per topic and mode, and why.

lockstep: every topic RELIABLE with a deep queue: the run must be deterministic, so nothing may
  be dropped, and the player paces the graph so queues never fill. TRANSIENT_LOCAL too: a
  reader that matches late (endpoint discovery between hosts can lag the graph view) still
  gets every sample the writer has already sent.
live: inputs and exchange are sensor-like: BEST_EFFORT, shallow. A late sample is worth less
  than the next one, the consensus in running-sum form survives lost exchange messages, and a
  reliable link would let one slow reader stall its writer. Publishers stay RELIABLE, which
  matches both kinds of subscriber (a best-effort writer would not match a reliable reader).
  The bridge's inputs (the player's or the lab's topics) are kept 100 deep, the agents' 10: a
  source that was held off the CPU sends its backlog in a burst, which a shallow queue would
  drop for every robot at once (4 robots at 500 Hz: 98.2-99.2 % -> 99.4-99.8 % of the samples
  estimated), while an agent that works off a backlog of its own runs late against its
  neighbours, which costs the edges more than a lost sample (100 deep there, the end robots'
  z_i never settled).
estimate: RELIABLE in both modes, so that a recorder gets every estimate; VOLATILE, since a
  late joiner wants new estimates, not history.
"""
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

LOCKSTEP_DEPTH = 2000
SOURCE_DEPTH = 100


def publisher_qos(mode: str) -> QoSProfile:
    if mode == "lockstep":
        return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=LOCKSTEP_DEPTH,
                          reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=50, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


def input_qos(mode: str, depth: int = 10) -> QoSProfile:
    if mode == "lockstep":
        return publisher_qos(mode)
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth, reliability=ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.VOLATILE)


def estimate_qos() -> QoSProfile:
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=LOCKSTEP_DEPTH,
                      reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)


MODES = ("lockstep", "live")
