"""Reference CDR bytes: rosbags' own serializer, against which the package's encoders are tested."""

from __future__ import annotations

from typing import Any

from moto_vib_ros.recording.bagio import TYPESTORE
from moto_vib_ros.recording.contract_bag import encode_contract
from moto_vib_ros.synthetic.sample_bags import ACCEL_NOISE


def serialize(msg: Any, msgtype: str) -> bytes:
    """``msg`` as rosbags serializes it (little-endian CDR)."""
    return bytes(TYPESTORE.serialize_cdr(msg, msgtype))


def encode_input(topic: str, t: float, value: float) -> bytes:
    """The bytes the sample bags' writer gives a contract message (its struct encoder, SYNTHETIC frame)."""
    return encode_contract(topic, t, value, "synthetic_", ACCEL_NOISE**2)
