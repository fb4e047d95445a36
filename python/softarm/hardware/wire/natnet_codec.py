"""NatNet wire codec (OptiTrack Motive streaming protocol), versions 3.0, 3.1, 4.0 and 4.1.

Written for softarm from the protocol layout (shared/DESIGN.md section 4). Every packet is
``u16 message id | u16 payload bytes | payload``, little-endian. This module only packs and
parses packets (no sockets, no threads); the client that uses it is
:mod:`softarm.hardware.drivers.natnet_client`, the simulated server
:mod:`softarm.hardware.sim.motive_sim`. What the client does with these packets:

* handshakes on the command port (NAT_CONNECT -> NAT_SERVERINFO: application name and version,
  NatNet version, clock frequency, data port and multicast group when the server sends them);
* requests model definitions (NAT_REQUEST_MODELDEF -> NAT_MODELDEF: marker sets, rigid bodies);
* receives frames of data (NAT_FRAMEOFDATA), unicast (frames come back to the command socket,
  kept alive with NAT_KEEPALIVE) or multicast (group joined on the configured interface);
* decodes 4.1 frames, whose blocks each start with ``i32 count, i32 byte count`` so unknown or
  unneeded blocks are skipped by size, and 3.x / 4.0 frames, which have no byte counts.

A rigid body on the wire is 38 bytes: i32 id, f32 x y z, f32 qx qy qz qw, f32 mean error,
i16 params (bit 0 = tracking valid). This driver converts at the edge: positions and mean error
are multiplied by ``length_scale`` to give metres (Motive streams metres by default, so 1.0; use
1e-3 if Motive is set to millimetres) and quaternions are returned as (w, x, y, z). Use the
tracking-valid bit, not the error, to detect a lost body.

Malformed packets never raise out of the receiver: they are dropped and counted in ``stats``.
"""

from __future__ import annotations

import socket
import struct
from dataclasses import dataclass

# message ids
NAT_CONNECT = 0
NAT_SERVERINFO = 1
NAT_REQUEST = 2
NAT_RESPONSE = 3
NAT_REQUEST_MODELDEF = 4
NAT_MODELDEF = 5
NAT_REQUEST_FRAMEOFDATA = 6
NAT_FRAMEOFDATA = 7
NAT_MESSAGESTRING = 8
NAT_DISCONNECT = 9
NAT_KEEPALIVE = 10
NAT_UNRECOGNIZED_REQUEST = 100

DEFAULT_COMMAND_PORT = 1510
DEFAULT_DATA_PORT = 1511
DEFAULT_MULTICAST_GROUP = "239.255.42.99"
SUPPORTED_VERSIONS = ((3, 0), (3, 1), (4, 0), (4, 1))
MAX_PACKET = 65503  # largest UDP payload over IPv4 minus our 4-byte header ceiling

# model definition dataset types
DATASET_MARKERSET = 0
DATASET_RIGIDBODY = 1

_HDR = struct.Struct("<HH")
_I32 = struct.Struct("<i")
_U32 = struct.Struct("<I")
_RB = struct.Struct("<i3f4ffh")          # 38 bytes
_LABELED = struct.Struct("<i3ffhf")      # 26 bytes
_ASSET_MARKER = struct.Struct("<i3ffhf")  # 26 bytes
_SUFFIX_3 = struct.Struct("<IIdQQQ")
_PRECISION = struct.Struct("<II")
_I16 = struct.Struct("<h")
_U16 = struct.Struct("<H")
_V3 = struct.Struct("<3f")

FRAME_RECORDING = 0x01
FRAME_MODELS_CHANGED = 0x02
RB_TRACKING_VALID = 0x01


class NatNetError(RuntimeError):
    """Base of the NatNet errors."""


class NatNetParseError(NatNetError, ValueError):
    """A packet that does not follow the NatNet layout (dropped and counted by the client)."""


class NatNetTimeout(NatNetError, TimeoutError):
    """The server did not answer a request in time."""


class UnsupportedVersion(NatNetError):
    """The server streams a NatNet version this client does not decode."""


# ---- data ----------------------------------------------------------------------------------------

@dataclass(frozen=True)
class ServerInfo:
    """NAT_SERVERINFO: who is streaming, which NatNet version, and where."""

    app_name: str
    app_version: tuple[int, int, int, int]
    natnet_version: tuple[int, int, int, int]
    clock_frequency_hz: int | None = None
    data_port: int | None = None
    multicast: bool | None = None
    multicast_group: str | None = None

    @property
    def version(self) -> tuple[int, int]:
        """(major, minor) NatNet version."""
        return self.natnet_version[:2]


@dataclass(frozen=True)
class RigidBody:
    """A rigid body of one frame. position (3,) in m, orientation (4,) as (w, x, y, z),
    mean_error in m (mean marker residual), tracking_valid from bit 0 of the params."""

    id: int
    position: tuple[float, float, float]
    orientation: tuple[float, float, float, float]
    mean_error: float
    tracking_valid: bool


@dataclass(frozen=True)
class MarkerSet:
    """A named set of marker positions, each (3,) in m."""

    name: str
    positions: tuple[tuple[float, float, float], ...]


@dataclass(frozen=True)
class LabeledMarker:
    """A labelled marker: id, position (3,) in m, size in m, params bits, residual in m."""

    id: int
    position: tuple[float, float, float]
    size: float
    params: int
    residual: float


@dataclass(frozen=True)
class MocapFrame:
    """One NAT_FRAMEOFDATA. Times: ``timestamp_s`` is Motive's frame time (s); the three
    ``stamp_*`` are high-resolution clock ticks (see ServerInfo.clock_frequency_hz);
    ``precision_s``/``precision_frac`` are the 4.1 PTP-style time stamp (0 before 4.1)."""

    frame_number: int
    rigid_bodies: tuple[RigidBody, ...]
    marker_sets: tuple[MarkerSet, ...] = ()
    labeled_markers: tuple[LabeledMarker, ...] = ()
    timecode: int = 0
    timecode_sub: int = 0
    timestamp_s: float = 0.0
    stamp_camera_mid_exposure: int = 0
    stamp_data_received: int = 0
    stamp_transmit: int = 0
    precision_s: int = 0
    precision_frac: int = 0
    params: int = 0

    @property
    def is_recording(self) -> bool:
        """Motive is recording (frame params bit 0)."""
        return bool(self.params & FRAME_RECORDING)

    @property
    def models_changed(self) -> bool:
        """The tracked models changed; request model definitions again (params bit 1)."""
        return bool(self.params & FRAME_MODELS_CHANGED)

    def body(self, body_id: int) -> RigidBody | None:
        """The rigid body with ``body_id``, or None if absent from this frame."""
        for rb in self.rigid_bodies:
            if rb.id == body_id:
                return rb
        return None


@dataclass(frozen=True)
class RigidBodyDescription:
    """Model definition of a rigid body: name, id, parent id (-1 none), offset (3,) in m,
    marker positions (k, 3) in m relative to the body, marker active labels and names."""

    name: str
    id: int
    parent_id: int = -1
    offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    marker_positions: tuple[tuple[float, float, float], ...] = ()
    marker_labels: tuple[int, ...] = ()
    marker_names: tuple[str, ...] = ()


@dataclass(frozen=True)
class ModelDefinitions:
    """NAT_MODELDEF: marker sets (name, marker names) and rigid body descriptions."""

    marker_sets: tuple[tuple[str, tuple[str, ...]], ...] = ()
    rigid_bodies: tuple[RigidBodyDescription, ...] = ()
    skipped: int = 0  # datasets of other kinds, skipped by their byte count (4.1)


# ---- low-level reader ------------------------------------------------------------------------

class _Reader:
    """Bounds-checked little-endian reader; every failure is a NatNetParseError."""

    __slots__ = ("buf", "end", "pos")

    def __init__(self, buf: bytes | memoryview, pos: int = 0, end: int | None = None) -> None:
        self.buf = buf
        self.pos = pos
        self.end = len(buf) if end is None else end

    def remaining(self) -> int:
        return self.end - self.pos

    def unpack(self, s: struct.Struct) -> tuple:
        if self.pos + s.size > self.end:
            raise NatNetParseError(f"packet truncated at byte {self.pos} (need {s.size} more)")
        v = s.unpack_from(self.buf, self.pos)
        self.pos += s.size
        return v

    def i32(self) -> int:
        return self.unpack(_I32)[0]

    def count(self, min_item: int, what: str) -> int:
        n = self.i32()
        if n < 0 or n * min_item > self.remaining():
            raise NatNetParseError(f"{what} count {n} impossible with {self.remaining()} bytes left")
        return n

    def cstring(self, limit: int = 4096) -> str:
        stop = min(self.end, self.pos + limit)
        idx = bytes(self.buf[self.pos:stop]).find(b"\x00")
        if idx < 0:
            raise NatNetParseError(f"unterminated string at byte {self.pos}")
        raw = bytes(self.buf[self.pos:self.pos + idx])
        self.pos += idx + 1
        return raw.decode("utf-8", errors="replace")

    def skip(self, n: int) -> None:
        if n < 0 or self.pos + n > self.end:
            raise NatNetParseError(f"cannot skip {n} bytes at byte {self.pos}")
        self.pos += n


def _has_byte_counts(version: tuple[int, int]) -> bool:
    return tuple(version[:2]) >= (4, 1)


def check_version(version: tuple[int, ...]) -> tuple[int, int]:
    """(major, minor) if this client decodes that NatNet version, else UnsupportedVersion."""
    v = (int(version[0]), int(version[1]))
    if v not in SUPPORTED_VERSIONS:
        raise UnsupportedVersion(f"NatNet {v[0]}.{v[1]} is not supported; this client decodes "
                                 f"{', '.join(f'{a}.{b}' for a, b in SUPPORTED_VERSIONS)} (set "
                                 f"Motive's streaming to one of them)")
    return v


# ---- packet header -----------------------------------------------------------------------------

def split_packet(data: bytes) -> tuple[int, memoryview]:
    """Check the 4-byte header and return (message id, payload view)."""
    if len(data) < 4:
        raise NatNetParseError(f"packet of {len(data)} bytes is shorter than the 4-byte header")
    msg_id, size = _HDR.unpack_from(data, 0)
    if size != len(data) - 4:
        raise NatNetParseError(f"header says {size} payload bytes, packet has {len(data) - 4}")
    return msg_id, memoryview(data)[4:]


def make_packet(msg_id: int, payload: bytes = b"") -> bytes:
    """Build one packet: header + payload."""
    if len(payload) > MAX_PACKET:
        raise ValueError(f"NatNet payload of {len(payload)} bytes exceeds {MAX_PACKET}")
    return _HDR.pack(msg_id, len(payload)) + payload


# ---- server info ----------------------------------------------------------------------------------

def parse_server_info(payload: bytes | memoryview) -> ServerInfo:
    """Decode a NAT_SERVERINFO payload (the connection-info tail is optional)."""
    r = _Reader(payload)
    if r.remaining() < 264:
        raise NatNetParseError(f"server info of {r.remaining()} bytes, need at least 264")
    name = bytes(payload[:256]).split(b"\x00", 1)[0].decode("utf-8", errors="replace")
    r.skip(256)
    app = r.unpack(struct.Struct("<4B"))
    nn = r.unpack(struct.Struct("<4B"))
    freq = port = mc = group = None
    if r.remaining() >= 15:
        (freq,) = r.unpack(struct.Struct("<Q"))
        port, mc_flag = r.unpack(struct.Struct("<HB"))
        mc = bool(mc_flag)
        group = socket.inet_ntoa(bytes(r.unpack(struct.Struct("<4s"))[0]))
    return ServerInfo(name, tuple(app), tuple(nn), freq, port, mc, group)


def pack_server_info(info: ServerInfo) -> bytes:
    """Encode a NAT_SERVERINFO payload including the connection-info tail."""
    name = info.app_name.encode("utf-8")[:255]
    out = name + b"\x00" * (256 - len(name))
    out += bytes(info.app_version) + bytes(info.natnet_version)
    out += struct.pack("<QHB", info.clock_frequency_hz or 0, info.data_port or 0,
                       1 if info.multicast else 0)
    out += socket.inet_aton(info.multicast_group or "0.0.0.0")
    return out


# ---- model definitions ------------------------------------------------------------------------------

def pack_model_definitions(defs: ModelDefinitions, version: tuple[int, int]) -> bytes:
    """Encode a NAT_MODELDEF payload for NatNet ``version``."""
    bc = _has_byte_counts(version)
    items = []
    for name, markers in defs.marker_sets:
        body = name.encode() + b"\x00" + _I32.pack(len(markers))
        body += b"".join(m.encode() + b"\x00" for m in markers)
        items.append((DATASET_MARKERSET, body))
    for rb in defs.rigid_bodies:
        k = len(rb.marker_positions)
        body = rb.name.encode() + b"\x00" + struct.pack("<ii3f", rb.id, rb.parent_id, *rb.offset)
        body += _I32.pack(k) + b"".join(_V3.pack(*p) for p in rb.marker_positions)
        labels = rb.marker_labels or (0,) * k
        body += struct.pack(f"<{k}i", *labels)
        if version[0] >= 4:
            names = rb.marker_names or tuple(f"{rb.name}_{i + 1}" for i in range(k))
            body += b"".join(n.encode() + b"\x00" for n in names)
        items.append((DATASET_RIGIDBODY, body))
    out = _I32.pack(len(items))
    for kind, body in items:
        out += _I32.pack(kind) + (_I32.pack(len(body)) if bc else b"") + body
    return out


def parse_model_definitions(payload: bytes | memoryview,
                            version: tuple[int, int]) -> ModelDefinitions:
    """Decode a NAT_MODELDEF payload. In 4.1 unknown dataset kinds are skipped by size; in
    3.x / 4.0 an unknown kind cannot be skipped and raises NatNetParseError."""
    bc = _has_byte_counts(version)
    r = _Reader(payload)
    n = r.count(4, "dataset")
    msets: list = []
    rbs: list = []
    skipped = 0
    for _ in range(n):
        kind = r.i32()
        size = r.count(1, "dataset size") if bc else None
        start = r.pos
        if kind == DATASET_MARKERSET:
            name = r.cstring()
            k = r.count(1, "marker name")
            msets.append((name, tuple(r.cstring() for _ in range(k))))
        elif kind == DATASET_RIGIDBODY:
            name = r.cstring()
            rid, parent, ox, oy, oz = r.unpack(struct.Struct("<ii3f"))
            if tuple(version[:2]) >= (4, 2):
                r.skip(16)
            k = r.count(16, "rigid body marker")
            pos = tuple(r.unpack(_V3) for _ in range(k))
            labels = tuple(r.i32() for _ in range(k))
            names = tuple(r.cstring() for _ in range(k)) if version[0] >= 4 else ()
            rbs.append(RigidBodyDescription(name, rid, parent, (ox, oy, oz), pos, labels, names))
        elif bc:
            r.skip(size)
            skipped += 1
        else:
            raise NatNetParseError(f"dataset kind {kind} cannot be skipped in NatNet "
                                   f"{version[0]}.{version[1]} (no byte counts)")
        if bc and r.pos - start != size:
            raise NatNetParseError(f"dataset kind {kind} is {r.pos - start} bytes, header says "
                                   f"{size}")
    return ModelDefinitions(tuple(msets), tuple(rbs), skipped)


# ---- frames ----------------------------------------------------------------------------------------

def _block(items: list[bytes], bc: bool) -> bytes:
    body = b"".join(items)
    return _I32.pack(len(items)) + (_I32.pack(len(body)) if bc else b"") + body


def _pack_rb(rb: RigidBody) -> bytes:
    w, x, y, z = rb.orientation
    return _RB.pack(rb.id, *rb.position, x, y, z, w, rb.mean_error,
                    RB_TRACKING_VALID if rb.tracking_valid else 0)


def pack_frame(f: MocapFrame, version: tuple[int, int]) -> bytes:
    """Encode a NAT_FRAMEOFDATA payload for NatNet ``version`` (positions in m, (w,x,y,z) in,
    NatNet's (qx, qy, qz, qw) on the wire)."""
    bc = _has_byte_counts(version)
    out = [_U32.pack(f.frame_number & 0xFFFFFFFF)]
    msets = [m.name.encode() + b"\x00" + _I32.pack(len(m.positions))
             + b"".join(_V3.pack(*p) for p in m.positions) for m in f.marker_sets]
    out.append(_block(msets, bc))
    out.append(_block([], bc))                                   # legacy unlabelled markers
    out.append(_block([_pack_rb(rb) for rb in f.rigid_bodies], bc))
    out.append(_block([], bc))                                   # skeletons
    if bc:
        out.append(_block([], bc))                               # assets (4.1)
    out.append(_block([_LABELED.pack(m.id, *m.position, m.size, m.params, m.residual)
                       for m in f.labeled_markers], bc))
    out.append(_block([], bc))                                   # force plates
    out.append(_block([], bc))                                   # devices
    out.append(_SUFFIX_3.pack(f.timecode, f.timecode_sub, f.timestamp_s,
                              f.stamp_camera_mid_exposure, f.stamp_data_received,
                              f.stamp_transmit))
    if bc:
        out.append(_PRECISION.pack(f.precision_s, f.precision_frac))
    out.append(_U16.pack(f.params & 0xFFFF))  # the i16 params word, as its 16 bits
    return b"".join(out)


def _read_rb(r: _Reader, scale: float) -> RigidBody:
    rid, x, y, z, qx, qy, qz, qw, err, params = r.unpack(_RB)
    if scale != 1.0:
        x, y, z, err = x * scale, y * scale, z * scale, err * scale
    return RigidBody(rid, (x, y, z), (qw, qx, qy, qz), err, bool(params & RB_TRACKING_VALID))


def _skip_channels(r: _Reader) -> None:
    r.i32()  # id
    for _ in range(r.count(4, "channel")):
        r.skip(4 * r.count(4, "channel frame"))


def parse_frame(payload: bytes | memoryview, version: tuple[int, int],
                length_scale: float = 1.0) -> MocapFrame:
    """Decode a NAT_FRAMEOFDATA payload of NatNet ``version``; lengths times ``length_scale``
    give metres. Raises NatNetParseError on anything that does not fit the layout."""
    bc = _has_byte_counts(version)
    r = _Reader(payload)
    s = length_scale

    def block_head(min_item: int, what: str) -> tuple[int, int | None]:
        n = r.count(min_item, what)
        size = r.count(1, f"{what} byte") if bc else None
        if bc and n * min_item > size:
            raise NatNetParseError(f"{what} block: {n} items cannot fit in {size} bytes")
        return n, size

    (frame_number,) = r.unpack(_U32)
    # marker sets
    n, size = block_head(5, "marker set")
    start = r.pos
    msets = []
    for _ in range(n):
        name = r.cstring()
        k = r.count(12, "marker")
        pts = tuple(tuple(c * s for c in r.unpack(_V3)) for _ in range(k))
        msets.append(MarkerSet(name, pts))
    if bc and r.pos - start != size:
        raise NatNetParseError(f"marker sets are {r.pos - start} bytes, header says {size}")
    # legacy unlabelled markers
    n, size = block_head(12, "unlabelled marker")
    r.skip(size if bc else 12 * n)
    # rigid bodies
    n, size = block_head(_RB.size, "rigid body")
    if bc and size != n * _RB.size:
        raise NatNetParseError(f"{n} rigid bodies need {n * _RB.size} bytes, header says {size}")
    bodies = tuple(_read_rb(r, s) for _ in range(n))
    # skeletons
    n, size = block_head(8, "skeleton")
    if bc:
        r.skip(size)
    else:
        for _ in range(n):
            r.i32()
            r.skip(_RB.size * r.count(_RB.size, "skeleton rigid body"))
    # assets (4.1 only)
    if bc:
        n, size = block_head(12, "asset")
        r.skip(size)
    # labelled markers
    n, size = block_head(_LABELED.size, "labelled marker")
    if bc and size != n * _LABELED.size:
        raise NatNetParseError(f"{n} labelled markers need {n * _LABELED.size} bytes, "
                               f"header says {size}")
    labeled = []
    for _ in range(n):
        mid, x, y, z, size_m, params, resid = r.unpack(_LABELED)
        labeled.append(LabeledMarker(mid, (x * s, y * s, z * s), size_m * s, params, resid * s))
    # force plates and devices
    for what in ("force plate", "device"):
        n, size = block_head(8, what)
        if bc:
            r.skip(size)
        else:
            for _ in range(n):
                _skip_channels(r)
    tc, tcs, ts, cam, recv, tx = r.unpack(_SUFFIX_3)
    ps = pf = 0
    if bc:
        ps, pf = r.unpack(_PRECISION)
    (params,) = r.unpack(_I16)
    return MocapFrame(frame_number, bodies, tuple(msets), tuple(labeled), tc, tcs, ts, cam, recv,
                      tx, ps, pf, params & 0xFFFF)
