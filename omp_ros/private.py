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
from rclpy.executors import SingleThreadedExecutor, TimeoutException
from rclpy.node import Node


TAKE_LIMIT = 0.1  # [s] wall: how long one take_ready goes on at most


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
                   each: Callable[[], None] | None = None,
                   gather: Callable[[], None] | None = None) -> bool:
        """
        Spin in waits of ``every`` [s] until done() or ``timeout`` [s] has passed; done().

        ``each``, if given, is called before every wait (to raise when something died).
        ``gather``, if given, is called in place of each wait (it sleeps while what comes
        queues up), and then everything that came is taken (take_ready): a stream of
        messages costs a wait set a gathering, not one a message.
        """
        deadline = time.monotonic() + timeout
        while not done():
            if each is not None:
                each()
            if time.monotonic() > deadline:
                return False
            if gather is None:
                self.executor.spin_once(timeout_sec=every)
            else:
                gather()
                self.take_ready()
        return True

    def take_ready(self, limit: float = TAKE_LIMIT) -> None:
        """
        Run every callback that is ready, without waiting: rounds until one finds none.

        After ``limit`` [s] of wall time no round begins: a stream faster than its callbacks
        (or one they feed) waits for the next take, and the spin looks around meanwhile.
        """
        end = time.monotonic() + limit
        taken = True
        while taken and time.monotonic() < end:
            taken = False
            try:
                while True:  # the callbacks one wait found ready; then TimeoutException
                    handler, _, _ = self.executor.wait_for_ready_callbacks(timeout_sec=0)
                    handler()
                    handler.result()  # raises what the callback raised
                    taken = True
            except TimeoutException:
                pass

    def close(self) -> None:
        """
        Shut the executor down, destroy the node, shut its context down and destroy it.

        The executor first: the wait it was taking callbacks from (spin_once takes one of
        those a wait found ready) holds the node's entities until it is dropped, and the node
        is not destroyed under it.
        """
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)
        self.context.destroy()
