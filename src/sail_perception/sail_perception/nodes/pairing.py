"""What a node's ``FrameAssembler`` drops, counted on its ``~/input_faults``: perception_node's and
chart_ranger_node's pairing by stamp (``sail_common.frames``) report the same faults under the same names."""

from __future__ import annotations

from sail_common.faults import FaultCounter
from sail_common.frames import AHEAD, BEHIND, DUPLICATE, EVICTED, LATE, SUPERSEDED, FrameAssembler

PAIRING = "pairing"
# What each count of the pairing means on ~/input_faults: (topic of the part offered or PAIRING, fault).
PAIRING_FAULTS = {LATE: "late stamp", DUPLICATE: "duplicate stamp", AHEAD: "stamp far ahead of the current frame",
                  BEHIND: "stamp far behind the current frame",
                  SUPERSEDED: "incomplete frame, superseded", EVICTED: "incomplete frame, evicted"}
PART_FAULTS = (LATE, DUPLICATE, AHEAD, BEHIND)  # counts an offer of its own part makes


class PairingFaults:
    """Reports the new counts of ``pairing`` after each offer: late, duplicate and far parts under the topic just
    offered (only an offer's own part can be one), incomplete frames under ``pairing``."""

    def __init__(self, pairing: FrameAssembler, faults: FaultCounter):
        self.pairing = pairing
        self.faults = faults
        self._counted = dict.fromkeys(PAIRING_FAULTS, 0)
        self._counts_total = 0

    def report(self, topic: str) -> None:
        counts = self.pairing.counts
        if counts.total() == self._counts_total:  # nothing was released or dropped
            return
        for kind, fault in PAIRING_FAULTS.items():
            for _ in range(counts[kind] - self._counted[kind]):
                self.faults.drop(topic if kind in PART_FAULTS else PAIRING, fault)
            self._counted[kind] = counts[kind]
        self._counts_total = counts.total()
