"""MAVLink 2 frames of the lockstep messages, packed and parsed without pymavlink's overhead.

Imports nothing from :mod:`auvsim`. The PX4 HIL bridge sends HIL_SENSOR every step (and
HIL_STATE_QUATERNION at up to every step, HIL_GPS, ODOMETRY) and reads one
HIL_ACTUATOR_CONTROLS back; pymavlink builds a message object, a header object and a
bytearray per frame on the way out, and parses the reply byte by byte through its state
machine on the way in. :class:`FramePacker` writes the same bytes as pymavlink's
``MAVLink.send`` (payload order, MAVLink 2 trailing-zero truncation, CRC with the message's
CRC extra, sequence number) from the message's own ``struct`` layout; :func:`split_frames`
takes whole unsigned frames of :data:`FAST_DECODED` messages off a received chunk and builds
the message objects pymavlink's ``decode`` would (fields, header), handing everything else
to pymavlink's parser in order. ``tests/telemetry/test_lockstep_fast_paths.py`` checks both
against pymavlink, byte by byte and field by field.

Signed links (``mav.signing.secret_key`` set or ``sign_outgoing``) always take pymavlink's
path.
"""

from __future__ import annotations

import struct

from pymavlink.dialects.v20 import common as mavlink

_HEADER = struct.Struct("<BBBBBBBHB")
_CRC = struct.Struct("<H")
MAGIC_V2 = 0xFD
HEADER_LEN = 10
#: Messages :func:`split_frames` decodes itself (the lockstep reply).
FAST_DECODED = {
    mavlink.MAVLINK_MSG_ID_HIL_ACTUATOR_CONTROLS: mavlink.MAVLink_hil_actuator_controls_message,
}


def _layout(message_class) -> tuple[tuple[int, int], ...]:
    """(start, end) in the unpacked tuple of each field, in constructor order."""
    spans, tip = {}, 0
    for name, length in zip(message_class.ordered_fieldnames, message_class.lengths):
        spans[name] = (tip, tip + length)
        tip += length
    return tuple(spans[name] for name in message_class.fieldnames)


_LAYOUTS = {msg_id: _layout(cls) for msg_id, cls in FAST_DECODED.items()}


#: pymavlink's CRC-16/MCRF4XX function (``fastcrc``'s, None without it).
_MCRF4XX = getattr(mavlink, "mcrf4xx", None)
_EXTRA = [bytes((extra,)) for extra in range(256)]


def _crc(frame_without_magic: bytes, crc_extra: int) -> int:
    if _MCRF4XX is not None:  # what mavlink.x25crc computes, without its objects
        return _MCRF4XX(_EXTRA[crc_extra], _MCRF4XX(frame_without_magic, 0xFFFF))
    crc = mavlink.x25crc(frame_without_magic)
    crc.accumulate(_EXTRA[crc_extra])
    return crc.crc


class FramePacker:
    """The wire bytes of one message type from its field values.

    Parameters
    ----------
    message_class : type
        A pymavlink ``MAVLink_*_message`` class without text (``char``) fields.

    Raises
    ------
    ValueError
        The message has a text field (pymavlink encodes those specially).
    """

    def __init__(self, message_class):
        if "char" in message_class.fieldtypes:
            raise ValueError(f"{message_class.msgname} has text fields: use pymavlink to send it")
        self.message_class = message_class
        self.msg_id = message_class.id
        self.crc_extra = message_class.crc_extra
        self.payload = message_class.unpacker
        arrays = dict(zip(message_class.ordered_fieldnames, message_class.array_lengths))
        self.order = tuple((name, arrays[name] > 0) for name in message_class.ordered_fieldnames)
        self.scalar = not any(is_array for _, is_array in self.order)
        self.names = message_class.ordered_fieldnames
        self.zeros = (0,) * len(self.names)

    def frame(self, mav: mavlink.MAVLink, fields: dict) -> bytes:
        """The frame of ``fields`` (keyword arguments of the message's ``*_encode``; omitted
        extension fields are 0) with ``mav``'s sequence number and ids, as ``mav.send``
        writes it (it does not advance the sequence: :meth:`MavlinkLink.send_fields` does)."""
        if self.scalar:
            values = map(fields.get, self.names, self.zeros)
        else:
            values = []
            for name, is_array in self.order:
                value = fields.get(name, 0)
                if is_array:
                    values.extend(value)
                else:
                    values.append(value)
        payload = self.payload.pack(*values).rstrip(b"\0") or b"\0"
        header = _HEADER.pack(
            MAGIC_V2, len(payload), 0, 0, mav.seq, mav.srcSystem, mav.srcComponent,
            self.msg_id & 0xFFFF, self.msg_id >> 16,
        )  # fmt: skip
        body = header + payload
        return body + _CRC.pack(_crc(body[1:], self.crc_extra))


def _decode(mav, msg_class, frame: bytes, mlen: int):
    """The message pymavlink's ``decode`` makes of a whole unsigned frame (None: bad CRC)."""
    (crc,) = _CRC.unpack_from(frame, HEADER_LEN + mlen)
    if crc != _crc(frame[1 : HEADER_LEN + mlen], msg_class.crc_extra):
        return None
    size = msg_class.unpacker.size
    payload = frame[HEADER_LEN : HEADER_LEN + mlen].ljust(size, b"\0")[:size]
    t = msg_class.unpacker.unpack(payload)
    fields = [t[a] if b - a == 1 else list(t[a:b]) for a, b in _LAYOUTS[msg_class.id]]
    message = msg_class(*fields)
    _, _, incompat, compat, seq, src, comp, low, high = _HEADER.unpack_from(frame)
    message._signed = False
    message._msgbuf = bytearray(frame)
    message._payload = bytearray(frame[6 : HEADER_LEN + mlen])
    message._crc = crc
    message._header = mavlink.MAVLink_header(
        low | high << 16, incompat, compat, mlen, seq, src, comp
    )
    return message


def split_frames(mav: mavlink.MAVLink, data: bytes) -> list:
    """The messages in ``data``, in order: whole unsigned :data:`FAST_DECODED` frames decoded
    here, everything else (and everything once pymavlink holds a partial frame, or on a
    signed link) through ``mav.parse_buffer``. BAD_DATA is left to the caller to drop."""
    if mav.buf_len() or mav.signing.secret_key is not None:
        return mav.parse_buffer(data) or []
    messages, start, n = [], 0, len(data)
    while start + HEADER_LEN <= n and data[start] == MAGIC_V2:
        mlen, incompat = data[start + 1], data[start + 2]
        end = start + HEADER_LEN + mlen + 2
        msg_id = data[start + 7] | data[start + 8] << 8 | data[start + 9] << 16
        msg_class = FAST_DECODED.get(msg_id)
        if msg_class is None or incompat or end > n:
            break
        message = _decode(mav, msg_class, data[start:end], mlen)
        if message is None:
            break  # a bad CRC: pymavlink's parser reports it and resynchronises
        mav.total_packets_received += 1
        mav.total_bytes_received += end - start
        messages.append(message)
        start = end
    if start < n:
        messages.extend(mav.parse_buffer(data[start:]) or [])
    return messages


def reset_parser(mav: mavlink.MAVLink) -> None:
    """Drop a partial frame ``mav`` holds (each UDP datagram holds whole frames: what is left
    of one is a truncated frame, not the start of the next datagram's)."""
    mav.buf, mav.buf_index = bytearray(), 0
    mav.expected_length = mavlink.HEADER_LEN_V1 + 2
