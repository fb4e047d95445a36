"""The sampled, delayed, saturated loop against the exactly integrated continuous loop."""

import numpy as np
import pytest
from softarm.manipulator import controllers, tracking
from softarm.manipulator.model import printed_model_25mm
from softarm.manipulator.sampled import track_sampled

pytestmark = pytest.mark.usefixtures("single_thread_blas")


@pytest.fixture(scope="module")
def model():
    return printed_model_25mm()


def test_fast_sampling_without_delay_converges_to_the_continuous_loop(model):
    ctrl = controllers.servo(model, noise_model=True)
    cont = tracking.track(model, ctrl, "ellipse", noise_and_disturbance=True)
    coarse = track_sampled(model, ctrl, dt_s=0.02, delay_samples=0, saturation_counts=None)
    fine = track_sampled(model, ctrl, dt_s=0.002, delay_samples=0, saturation_counts=None)
    # the sampling error shrinks with dt: the fine loop is 10x closer to the continuous one
    assert abs(fine.xy_nmae_percent - cont.xy_nmae_percent) < \
        0.2 * abs(coarse.xy_nmae_percent - cont.xy_nmae_percent)
    assert fine.xy_nmae_percent == pytest.approx(cont.xy_nmae_percent, rel=0.25)


def test_delay_and_saturation_act(model):
    ctrl = controllers.servo(model)
    free = track_sampled(model, ctrl, delay_samples=0, saturation_counts=None)
    delayed = track_sampled(model, ctrl, delay_samples=1, saturation_counts=None)
    clipped = track_sampled(model, ctrl, delay_samples=1, saturation_counts=2048.0)
    assert not free.diverged and free.peak_u_counts < 2048
    assert delayed.diverged                       # one sample of delay destabilizes this loop
    assert not clipped.diverged and clipped.peak_u_counts == 2048.0
    assert 0 < clipped.saturated_fraction < 1
    with pytest.raises(ValueError, match="delay_samples"):
        track_sampled(model, ctrl, delay_samples=-1)
    assert np.isfinite(clipped.xy_nmae_percent)
