"""bridge_node: integrates track and bridge with the wheel-rail contact; publishes the contact forces and
the deck deflection and acceleration."""

from __future__ import annotations

import numpy as np
from sensor_msgs.msg import JointState, PointCloud2

from ..model.partition import BridgePartition
from . import topics
from .messages import (
    Coupling,
    DeckAcceleration,
    Deflection,
    DeflectionPeak,
    ProtocolError,
    Role,
    coupling_msg,
    coupling_of,
    deck_acceleration_msg,
    deflection_msg,
    deflection_peak_msg,
)
from .participant import Participant
from .runtime import run_node


class BridgeNode(Participant):
    """On the free wheel displacements: integrate the coupling step, publish the contact forces and the deck."""

    role = Role.BRIDGE

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.part = BridgePartition(self.system, self.scenario["coupling.substeps"])
        self.part.warm_up()
        st = self.system.structure
        self.deck_names = [f"deck_{i:02d}_x{x - st.bridge_start:.3f}" for i, x in enumerate(st.deck_x)]
        self.n_wheels = self.system.vehicle.n_wheels
        self.dt_ns = round(self.system.dt * 1e9)
        self.contact_pub = self.create_publisher(JointState, topics.CONTACT, topics.PROTOCOL)
        self.deflection_pub = self.create_publisher(JointState, topics.DEFLECTION, topics.OUTPUT)
        self.peak_pub = self.create_publisher(JointState, topics.DEFLECTION_PEAK, topics.OUTPUT)
        # the deck acceleration of every sub-step, for the EN 1990 check (monitor_node)
        self.acceleration_pub = self.create_publisher(PointCloud2, topics.DECK_ACCELERATION, topics.OUTPUT)
        self.subscribe(JointState, topics.INTERFACE, self.on_interface, topics.PROTOCOL)
        self.ready([(self.contact_pub, 2), (self.deflection_pub, 2), (self.peak_pub, 1), (self.acceleration_pub, 1)])

    @property
    def fingerprint(self) -> str:
        return self.part.fingerprint

    def on_interface(self, msg: JointState) -> None:
        interface = self.decode(coupling_of, msg, topics.INTERFACE, (None, self.n_wheels))
        if not self.ours(interface.run_id):
            return
        self.expect_stamp(topics.INTERFACE, interface.ns)
        n, expected = len(interface.matrix), interface.ns // self.dt_ns - self.part.step
        if n != expected:
            raise ProtocolError(f"{self.full(topics.INTERFACE)}: step {interface.index} with {n} sub-steps where "
                                f"this run's has {expected}; {self.publishers_on(topics.INTERFACE)}")
        step0 = self.part.step
        out = self.part.advance(interface.matrix)
        t = (step0 + 1 + np.arange(n)) * self.system.dt  # sim time of every sub-step [s]
        x = self.system.wheel_x(t)
        ns = interface.ns
        self.publish(self.contact_pub, coupling_msg(Coupling(self.run_id, interface.index, ns,
                                                       np.hstack([x, out.wheel_loads]))))
        last = out.deck[-1]
        self.publish(self.deflection_pub, deflection_msg(ns, self.deck_names, Deflection(ns, last[:, 0], last[:, 2],
                                                                                         last[:, 1])))
        self.publish(self.peak_pub, deflection_peak_msg(self.deck_names, DeflectionPeak(ns, out.peak_deflection())))
        self.publish(self.acceleration_pub, deck_acceleration_msg(self.deck_names,
                                                                  DeckAcceleration(ns, t, out.deck_acceleration)))
        self.ack(ns)


def main(args: list[str] | None = None) -> int:
    return run_node(BridgeNode, args)


if __name__ == "__main__":
    import sys

    sys.exit(main())
