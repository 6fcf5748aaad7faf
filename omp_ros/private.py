"""
A node of this process on an rclpy context of its own, on a domain of its choosing.

The supervisor of a graph run, the bag re-runs, the tests' probe and the bag benchmark each
talk to the graph through one; ``spin_until`` spins it until a condition holds.
"""

from __future__ import annotations

import os
import time
from typing import Callable

from omp_ros.processes import dds_profile_env
from omp_ros.type_support import defer_generator
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node


class PrivateNode:
    """``node`` on a context of its own (``context``), with its executor (``executor``)."""

    def __init__(self, name: str, domain: int):
        # the graph's DDS profile, as its processes have it (read at this process's first
        # participant)
        os.environ.update(dds_profile_env())
        self.context = Context()
        rclpy.init(context=self.context, domain_id=domain)
        defer_generator()  # its first message type support, without rosidl's generator
        self.node = Node(name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def spin_until(self, done: Callable[[], bool], timeout: float, every: float = 0.05,
                   each: Callable[[], None] | None = None) -> bool:
        """
        Spin in waits of ``every`` [s] until done() or ``timeout`` [s] has passed; done().

        ``each``, if given, is called before every wait (to raise when something died).
        """
        deadline = time.monotonic() + timeout
        while not done():
            if each is not None:
                each()
            if time.monotonic() > deadline:
                return False
            self.executor.spin_once(timeout_sec=every)
        return True

    def close(self) -> None:
        """Destroy the node, shut its context down and destroy it (its DDS participant)."""
        self.node.destroy_node()
        self.executor.shutdown()
        rclpy.try_shutdown(context=self.context)
        self.context.destroy()
