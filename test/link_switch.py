"""
A link taken down and up, each switch read on the platform's own clock (test_faults_link.py).

Run inside the platform's network namespace (``nsenter -n``) with the run's ROS environment:
``python test/link_switch.py DEVICE STAMP:STATE +SECONDS:STATE ...`` (STATE down or up). The
first switch waits until /clock, which the plant beside it publishes whatever the link does,
reaches STAMP [ns of sim time]; each one after it comes SECONDS of wall time after the one
before, as a link's fault does. For each switch it prints ``STATE STAMP`` with the /clock
stamp it had once the link was set: the drops in the sim time that the base station's
outages and its bag's gaps are measured in (a loaded machine's plant runs behind the wall
clock, so a drop of some wall time lasts less sim time). Exit 1 if /clock does not come for
CLOCK_WAIT.
"""

import subprocess
import sys
import time

import rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

CLOCK_WAIT = 180.0  # [s] wall: the start of the run included (run.connect_timeout and more)


def main(argv: list[str]) -> int:
    """Switch ``argv[0]`` as ``argv[1:]`` say, printing the clock at each switch."""
    device, (first, *rest) = argv[0], [item.split(':') for item in argv[1:]]
    rclpy.init()
    node = rclpy.create_node('link_switch')
    now = [0]  # [ns] the latest /clock

    def on_clock(msg: Clock) -> None:
        now[0] = max(now[0], msg.clock.sec * 1_000_000_000 + msg.clock.nanosec)

    # the newest stamp only: a queue of old ones would read the clock late
    node.create_subscription(Clock, '/clock', on_clock,
                             QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT))

    def switch(state: str) -> None:
        subprocess.run(['ip', 'link', 'set', device, state], check=True)
        rclpy.spin_once(node, timeout_sec=0.0)  # the clock once the link is set
        print(f'{state} {now[0]}', flush=True)

    try:
        seen, moved = now[0], time.monotonic()
        while now[0] < int(first[0]):
            rclpy.spin_once(node, timeout_sec=0.002)
            if now[0] != seen:
                seen, moved = now[0], time.monotonic()
            elif time.monotonic() - moved > CLOCK_WAIT:
                print(f'no /clock for {CLOCK_WAIT} s at {now[0]} ns', flush=True)
                return 1
        switch(first[1])
        for after, state in rest:
            due = time.monotonic() + float(after)
            while time.monotonic() < due:
                rclpy.spin_once(node, timeout_sec=max(0.0, min(0.002, due - time.monotonic())))
            switch(state)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    raise SystemExit(main(sys.argv[1:]))
