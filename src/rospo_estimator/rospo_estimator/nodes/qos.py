"""QoS per topic and mode, and why.

lockstep: every topic RELIABLE with a deep queue: the run must be deterministic, so nothing may
  be dropped, and the player paces the graph so queues never fill. TRANSIENT_LOCAL too: a
  reader that matches late (endpoint discovery between hosts can lag the graph view) still
  gets every sample the writer has already sent.
live: inputs and exchange are sensor-like: BEST_EFFORT. A late sample is worth less
  than the next one, the consensus in running-sum form survives lost exchange messages, and a
  reliable link would let one slow reader stall its writer. Publishers stay RELIABLE, which
  matches both kinds of subscriber (a best-effort writer would not match a reliable reader).
  Inputs are LIVE_DEPTH deep: on two full cores a process can wait 20 ms and more for one,
  and 10 deep (20 ms at 500 Hz) lost what came meanwhile. With 4 robots at 500 Hz, 10 deep,
  the bridge took 19 839-19 842 of 20 001 batches and the agents estimated 97.4-98.9 % of the
  samples (three 40 s runs); 50 deep, every batch, and 99.9-100 % (five 40 s runs, the exchange
  10 or 50 deep), 99.2-100 % in three 60 s ones of four (in the fourth the machine held the
  graph longer than 100 ms: 93.4-97.7 %). The exchange stays
  EXCHANGE_DEPTH deep: a neighbour working off a backlog sends a burst, and in running-sum form
  the newest messages carry what the older ones did (exchanges 50 deep too: no clearer
  figures, and more deliveries of stale messages). (With a release before stage 5 paired
  messages by stamp, 100 deep everywhere, the end robots' z_i never settled at 500 Hz.)
estimate: RELIABLE in both modes, so that a recorder gets every estimate; VOLATILE, since a
  late joiner wants new estimates, not history.
join: RELIABLE and TRANSIENT_LOCAL, one deep: each robot's announcement, once, reaches the
  robots that start after it too.
"""
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

LOCKSTEP_DEPTH = 2000
LIVE_DEPTH = 50          # live inputs
EXCHANGE_DEPTH = 10      # live exchange


def publisher_qos(mode: str) -> QoSProfile:
    if mode == "lockstep":
        return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=LOCKSTEP_DEPTH,
                          reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=50, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


def input_qos(mode: str, depth: int = LIVE_DEPTH) -> QoSProfile:
    if mode == "lockstep":
        return publisher_qos(mode)
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth, reliability=ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.VOLATILE)


def exchange_qos(mode: str) -> QoSProfile:
    return input_qos(mode, EXCHANGE_DEPTH)


def estimate_qos() -> QoSProfile:
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=LOCKSTEP_DEPTH,
                      reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)


def join_qos() -> QoSProfile:
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)


JOIN_TOPIC = "/rospo/join"
MODES = ("lockstep", "live")
