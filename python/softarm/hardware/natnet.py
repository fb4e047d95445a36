"""NatNet client (OptiTrack Motive streaming protocol), versions 3.0, 3.1, 4.0 and 4.1.

Written for softarm from the protocol layout (shared/DESIGN.md section 4). Every packet is
``u16 message id | u16 payload bytes | payload``, little-endian. The client:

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

import collections
import select
import socket
import struct
import threading
import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from typing_extensions import Self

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


# ---- client -----------------------------------------------------------------------------------------

@dataclass
class ClientStats:
    """Counters of a NatNetClient."""

    packets: int = 0
    frames: int = 0
    malformed: int = 0
    before_server_info: int = 0
    out_of_order: int = 0
    queue_overflow: int = 0
    keepalives_sent: int = 0
    other: int = 0
    errors: list[str] = field(default_factory=list)


class NatNetClient:
    """Client for a Motive (or simulated Motive) server.

    Parameters
    ----------
    server_address : IP of the Motive host.
    local_interface : IP of the local interface to use; unicast sockets bind to it and the
        multicast group is joined on it (on a host with several interfaces, this chooses one).
    command_port : server command port (1510 in Motive).
    data_port : multicast data port (1511 in Motive); unused in unicast.
    multicast : receive frames by joining ``multicast_group``; otherwise unicast.
    timeout_s : time allowed per request attempt; ``retries`` attempts per request.
    keepalive_interval_s : period of NAT_KEEPALIVE in unicast (Motive drops silent clients).
    length_scale : factor from streamed length units to metres (1.0 if Motive streams metres).
    queue_size : frames buffered for get_frame(); the oldest are dropped (and counted) beyond.
    background : receive in a thread. With False nothing runs behind the caller's back: the
        caller (e.g. a real-time loop) calls poll() every cycle, which reads what has arrived
        without blocking and sends keep-alives. A second Python thread in a real-time process
        would hold the GIL at the moment the loop wakes up, so the fixed-rate loop uses False.
    """

    def __init__(self, server_address: str = "127.0.0.1", *, local_interface: str = "127.0.0.1",
                 command_port: int = DEFAULT_COMMAND_PORT, data_port: int = DEFAULT_DATA_PORT,
                 multicast: bool = False, multicast_group: str = DEFAULT_MULTICAST_GROUP,
                 timeout_s: float = 0.5, retries: int = 3, keepalive_interval_s: float = 1.0,
                 length_scale: float = 1.0, queue_size: int = 4096,
                 background: bool = True) -> None:
        self.server_address = server_address
        self.background = bool(background)
        self.local_interface = local_interface
        self.command_port = int(command_port)
        self.data_port = int(data_port)
        self.multicast = bool(multicast)
        self.multicast_group = multicast_group
        self.timeout_s = float(timeout_s)
        self.retries = int(retries)
        self.keepalive_interval_s = float(keepalive_interval_s)
        self.length_scale = float(length_scale)
        self.stats = ClientStats()
        self.server_info: ServerInfo | None = None
        self.version: tuple[int, int] | None = None
        self._frames: collections.deque[tuple[float, MocapFrame]] = collections.deque(
            maxlen=queue_size)
        self._cond = threading.Condition()
        self._replies: collections.deque[tuple[int, bytes]] = collections.deque(maxlen=64)
        self._latest: MocapFrame | None = None
        self._last_frame_number: int | None = None
        self._cmd: socket.socket | None = None
        self._data: socket.socket | None = None
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._keepalive = True
        self._next_keepalive = 0.0
        self._pending_bitstream: tuple[int, int] | None = None

    # ---- lifecycle ------------------------------------------------------------------------
    def connect(self) -> ServerInfo:
        """Open sockets, handshake and start receiving. Returns the server info."""
        self._cmd = socket.socket(socket.AF_INET, socket.SOCK_DGRAM, socket.IPPROTO_UDP)
        self._cmd.bind((self.local_interface, 0))
        self._cmd.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4 << 20)
        if self.multicast:
            self._data = self._join_multicast()
        self._stop.clear()
        if self.background:
            self._thread = threading.Thread(target=self._run, name="NatNetClient", daemon=True)
            self._thread.start()
        try:
            payload = self._request(NAT_CONNECT, b"Ping\x00" + bytes((4, 1, 0, 0)),
                                    NAT_SERVERINFO, "connect")
            info = parse_server_info(payload)
            self.version = check_version(info.natnet_version)
        except Exception:
            self.close()
            raise
        self.server_info = info
        return info

    def _join_multicast(self) -> socket.socket:
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM, socket.IPPROTO_UDP)
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4 << 20)
        # Binding to the group address (not INADDR_ANY) keeps other traffic to this port out.
        s.bind((self.multicast_group, self.data_port))
        mreq = socket.inet_aton(self.multicast_group) + socket.inet_aton(self.local_interface)
        s.setsockopt(socket.IPPROTO_IP, socket.IP_ADD_MEMBERSHIP, mreq)
        return s

    def close(self) -> None:
        """Say goodbye (NAT_DISCONNECT), stop the receiver and close the sockets."""
        if self._cmd is not None and self.server_info is not None:
            try:
                self._send(NAT_DISCONNECT, b"")
            except OSError:
                self.stats.errors.append("disconnect not sent")
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
            self._thread = None
        for s in (self._cmd, self._data):
            if s is not None:
                s.close()
        self._cmd = self._data = None
        self.server_info = None

    def __enter__(self) -> Self:
        self.connect()
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def set_keepalive(self, enabled: bool) -> None:
        """Enable or suspend keep-alives (tests use this to see the server drop us)."""
        self._keepalive = bool(enabled)

    # ---- requests -------------------------------------------------------------------------
    def _send(self, msg_id: int, payload: bytes) -> None:
        self._cmd.sendto(make_packet(msg_id, payload), (self.server_address, self.command_port))

    def _request(self, msg_id: int, payload: bytes, want: int, what: str) -> memoryview:
        for _ in range(self.retries):
            with self._cond:
                self._replies.clear()
            self._send(msg_id, payload)
            deadline = time.monotonic() + self.timeout_s
            with self._cond:
                while True:
                    for i, (rid, data) in enumerate(self._replies):
                        if rid == want or rid == NAT_UNRECOGNIZED_REQUEST:
                            del self._replies[i]
                            if rid == NAT_UNRECOGNIZED_REQUEST:
                                raise NatNetError(f"server did not recognise the {what} request")
                            return memoryview(data)
                    remaining = deadline - time.monotonic()
                    if remaining <= 0:
                        break
                    self._wait(remaining)
        raise NatNetTimeout(f"no answer to {what} from {self.server_address}:{self.command_port} "
                            f"after {self.retries} attempts of {self.timeout_s} s (is Motive "
                            f"streaming, and is the command port right?)")

    def model_definitions(self) -> ModelDefinitions:
        """Request and decode the model definitions (marker sets, rigid bodies)."""
        payload = self._request(NAT_REQUEST_MODELDEF, b"", NAT_MODELDEF, "model definitions")
        return parse_model_definitions(payload, self.version)

    def command(self, text: str) -> bytes:
        """Send a NAT_REQUEST command string (e.g. "Bitstream,3.1"); returns the raw response."""
        return bytes(self._request(NAT_REQUEST, text.encode() + b"\x00", NAT_RESPONSE, text))

    def request_bitstream(self, version: tuple[int, int]) -> None:
        """Ask the server to stream NatNet ``version`` (unicast only, as in Motive)."""
        v = check_version(version)
        # The receiver switches the decoding version the moment the server's answer arrives:
        # the frames right behind it in the socket are already in the new version.
        self._pending_bitstream = v
        try:
            resp = self.command(f"Bitstream,{v[0]}.{v[1]}")
        finally:
            self._pending_bitstream = None
        if len(resp) < 4 or _I32.unpack_from(resp, 0)[0] != 0:
            raise NatNetError(f"server refused to switch to NatNet {v[0]}.{v[1]}")
        with self._cond:
            self.version = v

    # ---- frames -----------------------------------------------------------------------------
    def get_frame(self, timeout_s: float = 1.0) -> MocapFrame | None:
        """Next frame in arrival order, waiting up to ``timeout_s``; None on timeout."""
        item = self.get_frame_with_time(timeout_s)
        return None if item is None else item[1]

    def get_frame_with_time(self, timeout_s: float = 1.0) -> tuple[float, MocapFrame] | None:
        """(local receive time in s from time.monotonic(), frame), or None on timeout."""
        deadline = time.monotonic() + timeout_s
        with self._cond:
            while not self._frames:
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    return None
                self._wait(remaining)
            return self._frames.popleft()

    def _wait(self, timeout_s: float) -> None:
        """Wait for news with the condition held: from the thread, or by receiving ourselves."""
        if self.background:
            self._cond.wait(timeout_s)
        else:
            self._pump(min(timeout_s, 0.05))

    def poll(self) -> int:
        """Receive what has arrived, without blocking, and send a keep-alive when due.
        Returns the number of datagrams handled. Only for ``background=False``."""
        n = self._pump(0.0)
        self._maybe_keepalive()
        return n

    def latest(self) -> MocapFrame | None:
        """Most recent frame (non-blocking), or None if none arrived yet."""
        return self._latest

    def drain(self) -> list[MocapFrame]:
        """All buffered frames, oldest first (non-blocking)."""
        with self._cond:
            out = [f for _, f in self._frames]
            self._frames.clear()
        return out

    # ---- receiver thread ------------------------------------------------------------------
    def _pump(self, timeout_s: float) -> int:
        """Wait up to ``timeout_s`` for datagrams and handle all that are queued."""
        socks = [x for x in (self._cmd, self._data) if x is not None]
        try:
            ready, _, _ = select.select(socks, [], [], timeout_s)
        except (OSError, ValueError):
            return 0
        n = 0
        for sock in ready:
            # read everything queued, bounded so one busy socket cannot starve the caller
            for _ in range(256):
                try:
                    data = sock.recv(65536, socket.MSG_DONTWAIT)
                except (BlockingIOError, InterruptedError):
                    break
                except OSError:
                    return n
                self._on_packet(data)
                n += 1
        return n

    def _maybe_keepalive(self) -> None:
        now = time.monotonic()
        if (not self.multicast and self.server_info is not None and self._keepalive
                and now >= self._next_keepalive):
            try:
                self._send(NAT_KEEPALIVE, b"")
                self.stats.keepalives_sent += 1
            except OSError:
                self.stats.errors.append("keepalive not sent")
            self._next_keepalive = now + self.keepalive_interval_s

    def _run(self) -> None:
        self._next_keepalive = time.monotonic() + self.keepalive_interval_s
        while not self._stop.is_set():
            if self._cmd is None:
                return
            self._pump(0.05)
            self._maybe_keepalive()

    def _on_packet(self, data: bytes) -> None:
        """Decode one datagram. Never raises: bad packets are counted and dropped."""
        now = time.monotonic()
        self.stats.packets += 1
        try:
            msg_id, payload = split_packet(data)
            if msg_id == NAT_FRAMEOFDATA:
                if self.version is None:
                    self.stats.before_server_info += 1
                    return
                frame = parse_frame(payload, self.version, self.length_scale)
                with self._cond:
                    last = self._last_frame_number
                    if last is not None and frame.frame_number <= last:
                        self.stats.out_of_order += 1
                    self._last_frame_number = frame.frame_number
                    if len(self._frames) == self._frames.maxlen:
                        self.stats.queue_overflow += 1
                    self._frames.append((now, frame))
                    self._latest = frame
                    self.stats.frames += 1
                    self._cond.notify_all()
            elif msg_id == NAT_SERVERINFO:
                info = parse_server_info(payload)
                with self._cond:
                    # Set the version here, not in connect(): frames can follow the server info
                    # immediately and must not be dropped for want of a version.
                    if tuple(info.natnet_version[:2]) in SUPPORTED_VERSIONS:
                        self.version = tuple(info.natnet_version[:2])
                    self._replies.append((msg_id, bytes(payload)))
                    self._cond.notify_all()
            elif msg_id == NAT_RESPONSE:
                with self._cond:
                    pend = self._pending_bitstream
                    if (pend is not None and len(payload) >= 4
                            and _I32.unpack_from(payload, 0)[0] == 0):
                        self.version = pend
                        self._pending_bitstream = None
                    self._replies.append((msg_id, bytes(payload)))
                    self._cond.notify_all()
            elif msg_id in (NAT_MODELDEF, NAT_UNRECOGNIZED_REQUEST,
                            NAT_MESSAGESTRING):
                with self._cond:
                    self._replies.append((msg_id, bytes(payload)))
                    self._cond.notify_all()
            else:
                self.stats.other += 1
        except (NatNetParseError, struct.error, UnicodeDecodeError, ValueError) as e:
            self.stats.malformed += 1
            if len(self.stats.errors) < 100:
                self.stats.errors.append(str(e))
