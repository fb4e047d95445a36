"""Our simulated Motive server decoded by an independent client: the `natnet` 0.3.0 package.

natnet 0.3.0 does not read the two u32 words of the 4.1 precision time stamp at the end of a
frame, so in 4.1 its FrameSuffix.param (and the recording / models-changed flags derived from
it) is really the low 16 bits of our precision_s. We therefore compare the rigid bodies (id,
position, orientation, mean error, tracking-valid) for 4.1 and 3.1, the frame suffix flags only
for 3.1 (where there is no precision time stamp), and check that the 4.1 misread is exactly the
known one.
"""

from __future__ import annotations

import time

import pytest
from softarm.hardware.drivers.natnet_client import NatNetClient
from softarm.hardware.sim.motive_sim import MotiveSimServer, pcc_arm_source

natnet_ext = pytest.importorskip("natnet", reason="independent client: pip install natnet==0.3.0")


def _run_external(srv: MotiveSimServer, n: int) -> tuple[list, list]:
    ext = natnet_ext.NatNetClient(server_ip_address="127.0.0.1", local_ip_address="127.0.0.1",
                                  command_port=srv.command_port, data_port=0,
                                  use_multicast=False)
    frames, descs = [], []
    ext.on_data_frame_received_event.handlers.append(frames.append)
    ext.on_data_description_received_event.handlers.append(descs.append)
    try:
        ext.connect(timeout=3.0)
        ext.request_modeldef()
        deadline = time.monotonic() + 10.0
        while (len(frames) < n or not descs) and time.monotonic() < deadline:
            ext.update_sync()
            time.sleep(0.001)
    finally:
        ext.shutdown()
    return frames, descs


@pytest.mark.parametrize("version", [(4, 1), (3, 1)])
def test_rigid_bodies_decoded_identically_by_natnet_package(version):
    src = pcc_arm_source(n_segments=3, lost={3: (40, 60)})
    with MotiveSimServer(src, rate_hz=480.0, version=version, keep_sent=True,
                         recording=True) as srv:
        from softarm.hardware.sim.motive_sim import default_descriptions
        srv.models = default_descriptions(3)
        ext_frames, descs = _run_external(srv, 300)
    assert len(ext_frames) >= 300
    sent = {f.frame_number: f for f in srv.sent}
    n_invalid = 0
    for ef in ext_frames:
        ours = sent[ef.prefix.frame_number]
        assert len(ef.rigid_bodies) == len(ours.rigid_bodies) == 3
        for e, o in zip(ef.rigid_bodies, ours.rigid_bodies, strict=True):
            assert e.id_num == o.id
            assert e.pos == o.position
            w, x, y, z = o.orientation
            assert e.rot == (x, y, z, w)           # natnet keeps NatNet's (qx, qy, qz, qw)
            assert e.marker_error == o.mean_error
            assert e.tracking_valid == o.tracking_valid
            n_invalid += not o.tracking_valid
        if version < (4, 1):
            assert ef.suffix.param == ours.params
            assert ef.suffix.is_recording is True
        else:
            # the documented misread: param comes from the precision time stamp's seconds
            assert ef.suffix.param == ours.precision_s & 0xFFFF
        assert ef.suffix.stamp_transmit == ours.stamp_transmit
    assert n_invalid > 0  # the lost-tracking frames were among those compared
    # model definitions
    (d,) = descs[:1]
    assert [(rb.name, rb.id_num) for rb in d.rigid_bodies] == [
        (rb.name, rb.id) for rb in srv.models.rigid_bodies]
    for e, o in zip(d.rigid_bodies, srv.models.rigid_bodies, strict=True):
        assert len(e.markers) == len(o.marker_positions)
        if version >= (4, 0):
            assert tuple(m.name for m in e.markers) == o.marker_names


def test_our_client_and_natnet_package_agree_on_same_server():
    """Both clients subscribed to one server at once see the same rigid bodies."""
    with MotiveSimServer(pcc_arm_source(n_segments=2), rate_hz=480.0, keep_sent=True) as srv:
        ours = NatNetClient(command_port=srv.command_port)
        ours.connect()
        try:
            ext_frames, _ = _run_external(srv, 200)
            mine = {f.frame_number: f for f in ours.drain()}
        finally:
            ours.close()
    common = [ef for ef in ext_frames if ef.prefix.frame_number in mine]
    assert len(common) >= 150
    for ef in common:
        o = mine[ef.prefix.frame_number]
        assert [(e.id_num, e.pos, e.rot, e.tracking_valid) for e in ef.rigid_bodies] == [
            (b.id, b.position, (*b.orientation[1:], b.orientation[0]), b.tracking_valid)
            for b in o.rigid_bodies]
