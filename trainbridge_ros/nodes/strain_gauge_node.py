"""strain_gauge_node: virtual strain gauges on the deck, published on /bridge/strain."""

from __future__ import annotations

import numpy as np
from sensor_msgs.msg import JointState

from ..model.strain import GaugeLayout, SignalConditioner, StrainGauges
from . import topics
from .messages import Role, deflection_of, joint_state
from .participant import Participant
from .runtime import run_node


class StrainGaugeNode(Participant):
    """On /bridge/deflection: strain of every gauge, conditioned, published every n-th coupling step."""

    role = Role.STRAIN_GAUGE

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        sc = self.scenario
        self.names = list(sc["gauges.names"])
        layout = GaugeLayout(tuple(self.names), np.asarray(sc["gauges.positions_m"]), np.asarray(sc["gauges.z_m"]))
        self.gauges = StrainGauges(layout, self.system.structure.deck_x, sc["gauges.method"],
                                   sc["gauges.stencil_step_m"])
        rate = 1.0 / (self.system.dt * sc["coupling.substeps"])
        self.conditioner = SignalConditioner(len(self.names), rate, sc["gauges.lowpass_hz"], sc["gauges.noise_std"],
                                             sc["gauges.seed"])
        self.every = sc["gauges.output_every"]
        self.count = 0
        self.last: tuple[int, np.ndarray] | None = None
        self.strain_pub = self.create_publisher(JointState, topics.STRAIN, topics.OUTPUT)
        self.subscribe(JointState, topics.DEFLECTION, self.on_deflection, topics.OUTPUT)
        self.ready([(self.strain_pub, 1)])

    def on_deflection(self, msg: JointState) -> None:
        d = self.decode(deflection_of, msg, topics.DEFLECTION, len(self.system.structure.deck_x))
        self.expect_stamp(topics.DEFLECTION, d.ns)
        eps = self.conditioner(self.gauges.strain(d.position, d.slope))
        ns = d.ns
        self.count += 1
        self.last = (ns, eps)
        if self.count % self.every == 0:  # the answer: the monitor acknowledges the step once it has recorded it
            self.publish(self.strain_pub, joint_state(ns, self.names, eps))
            self.last = None
        else:
            self.ack(ns)

    def on_end(self, ns: int) -> None:
        if self.last is not None:  # the final sample is always published
            self.publish(self.strain_pub, joint_state(self.last[0], self.names, self.last[1]))
            self.last = None


def main(args: list[str] | None = None) -> int:
    return run_node(StrainGaugeNode, args)


if __name__ == "__main__":
    import sys

    sys.exit(main())
