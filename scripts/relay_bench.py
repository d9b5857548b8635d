"""Bare rclpy relays with the graph's topics, types, QoS and lockstep rule, but no estimator:
the middleware's own cost, for scripts/bench_graph to set beside rospo's.

    python scripts/relay_bench.py bridge N
    python scripts/relay_bench.py agent ID NEIGHBOUR[,NEIGHBOUR...]
"""
import sys

import rclpy
from geometry_msgs.msg import PoseStamped, TwistStamped, WrenchStamped
from sensor_msgs.msg import JointState

from rospo_msgs.msg import Exchange, LoadEstimate

from rospo_estimator.nodes import qos
from rospo_estimator.nodes.util import spin


def bridge(n: int):
    node = rclpy.create_node("relay_bridge")
    q = qos.publisher_qos("lockstep")
    forces = [node.create_publisher(WrenchStamped, f"/agent_{i}/force", q) for i in range(1, n + 1)]
    twists = [node.create_publisher(TwistStamped, f"/agent_{i}/contact_twist", q) for i in range(1, n + 1)]
    node.create_subscription(JointState, "/rospo/joint_states", lambda m: None, q)
    node.create_subscription(PoseStamped, "/rospo/mocap/platform/pose", lambda m: None, q)

    def relay(i, msg):
        w = WrenchStamped()
        w.header = msg.header
        forces[i].publish(w)
        twists[i].publish(msg)

    for i in range(n):
        node.create_subscription(TwistStamped, f"/rospo/mocap/turret_{i + 1}/twist", lambda m, i=i: relay(i, m), q)
    return node


def agent(agent_id: int, neighbors: list[int]):
    node = rclpy.create_node(f"relay_agent_{agent_id}")
    q = qos.publisher_qos("lockstep")
    ex_pub = node.create_publisher(Exchange, f"/agent_{agent_id}/exchange", q)
    est_pub = node.create_publisher(LoadEstimate, f"/agent_{agent_id}/estimate", qos.estimate_qos())
    state = {"k": 0, "twist": [], "force": [], "inbox": {j: set() for j in neighbors}}

    def advance():
        while state["twist"] and state["force"]:
            k = state["k"]
            if k > 0 and any(k - 1 not in box for box in state["inbox"].values()):
                return
            twist = state["twist"].pop(0)
            state["force"].pop(0)
            for box in state["inbox"].values():
                box.discard(k - 1)
            ex = Exchange(agent_id=agent_id, sample=k, degree=len(neighbors))
            ex.header = twist.header
            ex_pub.publish(ex)
            est = LoadEstimate(agent_id=agent_id, sample=k)
            est.header = twist.header
            est_pub.publish(est)
            state["k"] = k + 1

    node.create_subscription(TwistStamped, f"/agent_{agent_id}/contact_twist",
                             lambda m: (state["twist"].append(m), advance()), q)
    node.create_subscription(WrenchStamped, f"/agent_{agent_id}/force", lambda m: (state["force"].append(m), advance()), q)
    for j in neighbors:
        node.create_subscription(Exchange, f"/agent_{j}/exchange",
                                 lambda m, j=j: (state["inbox"][j].add(m.sample), advance()), q)
    return node


def main(argv=None) -> None:
    argv = sys.argv[1:] if argv is None else argv
    rclpy.init()
    node = bridge(int(argv[1])) if argv[0] == "bridge" else agent(int(argv[1]), [int(j) for j in argv[2].split(",")])
    try:
        spin(node)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
