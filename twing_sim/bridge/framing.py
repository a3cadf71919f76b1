"""MAVLink stream framing that survives garbage, truncated frames and unknown ids.

pymavlink's own parser consumes a whole claimed frame length when a frame is corrupt, which
can swallow the next, valid frame. :class:`MavlinkFramer` scans for a start marker (0xFD for
MAVLink 2, 0xFE for MAVLink 1), waits until the claimed length has arrived, and decodes it with
pymavlink (CRC with the message's CRC_EXTRA, signature length honoured). On a failed decode it
moves on by *one* byte, so a valid frame after a truncated or corrupt one is always found.
Counted into a :class:`~twing_sim.bridge.lockstep.LinkCounters`: bytes outside any frame
(``garbage_bytes``), frames that failed to decode (``bad_frames``) and well-formed frames of
ids the dialect does not know (``unknown_messages``).
"""

from __future__ import annotations

from pymavlink.dialects.v20 import common as mavlink2

from twing_sim.bridge.lockstep import LinkCounters

__all__ = ["MavlinkFramer"]

_V2, _V1 = 0xFD, 0xFE


class MavlinkFramer:
    """Feed bytes, get decoded messages (see the module docstring)."""

    def __init__(self, mav: mavlink2.MAVLink, counters: LinkCounters) -> None:
        self.mav, self.counters = mav, counters
        self.buf = bytearray()

    def reset(self) -> None:
        """Drop a partial frame (a new connection starts a new stream)."""
        self.buf.clear()

    def feed(self, data: bytes) -> list[mavlink2.MAVLink_message]:
        c = self.counters
        c.bytes_in += len(data)
        buf = self.buf
        buf += data
        out, i, n = [], 0, len(buf)
        while i < n:
            if buf[i] != _V2 and buf[i] != _V1:
                j2, j1 = buf.find(_V2, i), buf.find(_V1, i)
                j = min(j for j in (j2, j1, n) if j >= 0)
                c.garbage_bytes += j - i
                i = j
                continue
            if n - i < 3:
                break
            total = (12 + buf[i + 1] + (13 if buf[i + 2] & 1 else 0)) if buf[i] == _V2 \
                else 8 + buf[i + 1]
            if n - i < total:
                break
            try:
                msg = self.mav.decode(bytearray(buf[i:i + total]))
            except mavlink2.MAVError:
                c.bad_frames += 1
                i += 1  # resynchronise from the next byte
                continue
            i += total
            if isinstance(msg, mavlink2.MAVLink_unknown):
                c.unknown_messages += 1
                continue
            c.messages_in += 1
            out.append(msg)
        del buf[:i]
        return out
