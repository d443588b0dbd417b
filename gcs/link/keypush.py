"""``push_key``: set a new MAVLink-2 signing key on vehicles over a link that is already signed.

MAVLink's key-sharing message is SETUP_SIGNING (id 256: target system and component, the 32-byte
key, an initial timestamp; an all-zero key and timestamp turn signing off; mavlink.io "Message
Signing"). PX4 (docs.px4.io "MAVLink Message Signing") takes it on any link, broadcast or
addressed to it, refuses it while armed, and once a key is active takes it only signed with
that key. SETUP_SIGNING has no answer, so the proof that a vehicle took the new key is that its
own frames then verify under the new key: the push closes the link that signed with the current
key and listens again with the new one, and a target heard there has rotated. A vehicle that
did not take it (armed, lost the message, another key) stays on its old key and is not heard.

Steps: a link with ``current`` (None: the vehicles have no key yet, SETUP_SIGNING goes unsigned)
hears the vehicles, the target is resolved (``gcs.targets``: ``all``, ``1-4,7``), each target gets
SETUP_SIGNING ``sends`` times (UDP may lose one), then a link with the new key waits for every
target for at most ``confirm_s``.
"""

from __future__ import annotations

import asyncio
import dataclasses
import os
from dataclasses import dataclass

from pymavlink.dialects.v20 import common as mavlink

from gcs.link.codec import SigningConfig, signing_timestamp_now
from gcs.link.config import LinkConfig
from gcs.link.link import Link
from gcs.targets import Groups, resolve

__all__ = ["KeyPushResult", "push_key"]

AUTOPILOT_COMPONENT = 1


@dataclass(frozen=True, slots=True)
class KeyPushResult:
    heard: list[int]  # what the link with the current key heard
    targets: list[int]  # what the target named among them
    confirmed: list[int]  # heard again, under the new key

    @property
    def missing(self) -> list[int]:
        return [s for s in self.targets if s not in self.confirmed]

    @property
    def ok(self) -> bool:
        return bool(self.targets) and not self.missing


def setup_signing(sysid: int, key: bytes, timestamp: int) -> mavlink.MAVLink_setup_signing_message:
    return mavlink.MAVLink_setup_signing_message(sysid, AUTOPILOT_COMPONENT, list(key), timestamp)


async def push_key(config: LinkConfig, new_key: bytes, *, current: SigningConfig | None, target: str = "all",
                   expect: int | None = None, hear_s: float = 10.0, confirm_s: float = 10.0, sends: int = 3,
                   groups: Groups | None = None) -> KeyPushResult:
    """Push ``new_key`` (32 bytes; all zeros turns signing off) to the vehicles ``target`` names.
    Raises ``gcs.targets.TargetError`` when the target names no heard vehicle."""
    if len(new_key) != 32:
        raise ValueError(f"a signing key is 32 bytes, got {len(new_key)}")
    link_id = current.link_id if current is not None else 0
    async with Link(dataclasses.replace(config, signing=current)) as old:
        try:
            await old.wait_for_vehicles(count=expect, timeout_s=hear_s)
        except TimeoutError:
            pass  # whoever was heard by then
        heard = sorted(old.sysids())
        targets = resolve(target, groups or Groups(), heard)
        stamp = 0 if new_key == bytes(32) else signing_timestamp_now()  # off: all-zero key *and* timestamp
        for k in range(sends):
            for sysid in targets:
                old.send(sysid, setup_signing(sysid, new_key, stamp))
            if k + 1 < sends:
                await asyncio.sleep(0.2)  # spacing the repeats (UDP), not waiting for anything
    if new_key == bytes(32):  # off: its frames come unsigned; a key nobody has rejects the still-signed
        signing = SigningConfig(os.urandom(32), link_id, accept_unsigned=True)
    else:
        signing = SigningConfig(new_key, link_id)
    confirmed: list[int] = []
    async with Link(dataclasses.replace(config, signing=signing)) as new:
        try:
            await new.wait_for_vehicles(sysids=targets, timeout_s=confirm_s)
        except TimeoutError:
            pass
        confirmed = [s for s in targets if s in new.sysids()]
    return KeyPushResult(heard, targets, confirmed)
