"""Watschel servo bridge: the keyframe sequence over a framed serial protocol to the ATmega328P firmware."""
from .bridge import (
                     Bridge,
                     BridgeError,
                     CapacityError,
                     NakError,
                     NoAnswerError,
                     PlayAck,
                     PortError,
                     PortInUseError,
                     SequenceRejected,
                     WireSequence,
                     to_wire,
)

__all__ = ["Bridge", "BridgeError", "CapacityError", "NakError", "NoAnswerError", "PlayAck", "PortError", "PortInUseError",
           "SequenceRejected", "WireSequence", "to_wire"]
