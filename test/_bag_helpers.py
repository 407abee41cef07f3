"""Helper processes for test_bag.py: a publisher of known messages and a subscriber that reports
what arrived and when. Run as scripts (``python test/_bag_helpers.py publish ...``) so every
participant is its own OS process talking over real DDS, as in a real run.

Known content, so a test can compare sets exactly:
  /bagtest/chatter  std_msgs/String       data 'msg 00000', 'msg 00001', ...   (reliable, volatile;
                                          the prefix and durability can be changed per publisher)
  /bagtest/odom     nav_msgs/Odometry     header.stamp = (1000 + i, 1000 * i), pose x = i
                                          (reliable, transient-local, as our nodes publish)
"""
import argparse
import json
import signal
import sys
import time

CHATTER = '/bagtest/chatter'
ODOM = '/bagtest/odom'


def chatter_payload(i: int, label: str = 'msg') -> str:
    return f'{label} {i:05d}'


def odom_stamp(i: int):
    return 1000 + i, 1000 * i


def _qos(transient_local: bool, depth: int = 1000):
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    durability = DurabilityPolicy.TRANSIENT_LOCAL if transient_local else DurabilityPolicy.VOLATILE
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth, reliability=ReliabilityPolicy.RELIABLE,
                      durability=durability)


def _emit(obj):
    print(json.dumps(obj), flush=True)


def _matched(node, publisher, wait_node) -> bool:
    """True once ``publisher`` has a subscriber, and (with ``wait_node``) once that node has a
    subscription this publisher can match. Waiting for a named node keeps the test honest even
    if a stray process on the same ROS domain subscribes to the topic too."""
    from rclpy.qos import DurabilityPolicy
    if publisher.get_subscription_count() < 1:
        return False
    if not wait_node:
        return True
    offered = publisher.qos_profile.durability
    for info in node.get_subscriptions_info_by_topic(publisher.topic_name):
        if info.node_name != wait_node:
            continue
        # A volatile publisher matches only volatile subscriptions (reliability: ours are reliable).
        requested = info.qos_profile.durability
        if offered == DurabilityPolicy.TRANSIENT_LOCAL or requested == DurabilityPolicy.VOLATILE:
            return True
    return False


def publish(args) -> int:
    """Publish ``count`` messages per topic at ``rate`` Hz once every topic has a subscriber."""
    import rclpy
    from nav_msgs.msg import Odometry
    from rclpy.duration import Duration
    from std_msgs.msg import String

    rclpy.init()
    node = rclpy.create_node(f'bagtest_publisher_{args.label}')
    chatter = node.create_publisher(String, CHATTER, _qos(args.chatter_transient_local))
    odom = None if args.no_odom else node.create_publisher(Odometry, ODOM, _qos(True))
    publishers = [p for p in (chatter, odom) if p is not None]
    deadline = time.monotonic() + args.wait_subs
    while not all(_matched(node, p, args.wait_node) for p in publishers):
        if time.monotonic() > deadline:
            _emit({'error': 'no subscriber'})
            return 3
        time.sleep(0.02)
    time.sleep(0.3)  # let the subscriber side finish matching too
    _emit({'started': time.monotonic()})
    period = 1.0 / args.rate
    start = time.monotonic()
    sent = 0
    worst_late = 0.0
    stop = {'now': False}
    signal.signal(signal.SIGTERM, lambda *_: stop.__setitem__('now', True))
    while sent < args.count and not stop['now']:
        # Absolute schedule: no drift even when a sleep overruns.
        delay = start + sent * period - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        else:
            worst_late = max(worst_late, -delay)
        chatter.publish(String(data=chatter_payload(sent, args.label)))
        if odom is not None:
            msg = Odometry()
            msg.header.stamp.sec, msg.header.stamp.nanosec = odom_stamp(sent)
            msg.header.frame_id = 'odom'
            msg.child_frame_id = 'base'
            msg.pose.pose.position.x = float(sent)
            msg.pose.pose.orientation.w = 1.0
            odom.publish(msg)
        sent += 1
    duration = time.monotonic() - start
    for pub in publishers:
        pub.wait_for_all_acked(Duration(seconds=5.0))
    _emit({'published': sent, 'duration_s': duration, 'worst_late_s': worst_late})
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


def subscribe(args) -> int:
    """Record arrival time (monotonic) and payload of /bagtest/chatter (and odom x) messages until
    ``expect`` chatter messages arrived or ``timeout`` passed."""
    import rclpy
    from nav_msgs.msg import Odometry
    from std_msgs.msg import String

    rclpy.init()
    node = rclpy.create_node('bagtest_subscriber')
    chatter, odom = [], []
    # Transient-local request: if the player starts a little before this subscription matched
    # (e.g. a stray subscriber satisfied its wait), its history still delivers every message.
    node.create_subscription(String, CHATTER, lambda m: chatter.append((time.monotonic(), m.data)),
                             _qos(True))
    node.create_subscription(Odometry, ODOM,
                             lambda m: odom.append((time.monotonic(), m.pose.pose.position.x)), _qos(True))
    _emit({'ready': True})
    deadline = time.monotonic() + args.timeout
    try:
        while time.monotonic() < deadline and (len(chatter) < args.expect or len(odom) < args.expect):
            rclpy.spin_once(node, timeout_sec=0.05)
    except Exception:  # noqa: BLE001  (shutdown by signal: report what arrived)
        pass
    _emit({'chatter': chatter, 'odom': odom})
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


def main(argv=None) -> int:
    parser = argparse.ArgumentParser()
    sub = parser.add_subparsers(dest='cmd', required=True)
    p = sub.add_parser('publish')
    p.add_argument('--count', type=int, default=200)
    p.add_argument('--rate', type=float, default=100.0)
    p.add_argument('--wait-subs', type=float, default=15.0)
    p.add_argument('--wait-node', default='', help='start only when this node subscribes (matching QoS)')
    p.add_argument('--label', default='msg', help='payload prefix of the chatter messages')
    p.add_argument('--no-odom', action='store_true', help='publish only the chatter topic')
    p.add_argument('--chatter-transient-local', action='store_true',
                   help='offer transient-local durability on chatter (default volatile)')
    s = sub.add_parser('subscribe')
    s.add_argument('--expect', type=int, required=True)
    s.add_argument('--timeout', type=float, default=20.0)
    args = parser.parse_args(argv)
    return publish(args) if args.cmd == 'publish' else subscribe(args)


if __name__ == '__main__':
    sys.exit(main())
