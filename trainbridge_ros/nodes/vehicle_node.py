"""vehicle_node: integrates the train and solves the wheel-rail contact against the bridge's interface."""

from __future__ import annotations

import numpy as np
from sensor_msgs.msg import Image

from ..model.errors import SolverError
from ..model.partition import VehiclePartition
from . import topics
from .messages import matrix_msg, matrix_of, ns_of
from .participant import Participant
from .runtime import run_node


class VehicleNode(Participant):
    """On /coupling/interface: integrate the coupling step, publish positions and contact forces."""

    def __init__(self) -> None:
        super().__init__("vehicle_node")
        self.part = VehiclePartition(self.system, self.sc["coupling.substeps"])
        self.part.warm_up()
        self.contact_pub = self.create_publisher(Image, topics.CONTACT, topics.RELIABLE)
        self.create_subscription(Image, topics.INTERFACE, self.on_interface, topics.RELIABLE)
        self.ready([(self.contact_pub, 2)])

    def on_interface(self, msg: Image) -> None:
        index, fingerprint = msg.header.frame_id.split()
        if fingerprint != self.part.fingerprint:
            raise SolverError(f"bridge_node's structure model {fingerprint} differs from the one this vehicle_node "
                              f"built ({self.part.fingerprint}): start both with the same scenario and substeps")
        r_free = matrix_of(msg)
        n = r_free.shape[0]
        step0 = self.part.step
        loads, _ = self.part.advance(r_free)
        x = self.system.wheel_x((step0 + 1 + np.arange(n)) * self.system.dt)
        ns = ns_of(msg.header.stamp)
        self.contact_pub.publish(matrix_msg(ns, index, np.hstack([x, loads])))
        self.ack(ns)


def main(args: list[str] | None = None) -> int:
    return run_node(VehicleNode, args)


if __name__ == "__main__":
    import sys

    sys.exit(main())
