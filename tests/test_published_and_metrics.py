import json

import numpy as np
import pytest
from softarm import metrics, published


def test_packaged_seed_values_match_shared(shared):
    ours = published.seed_values()
    theirs = json.loads((shared / "reference" / "seed_values.json").read_text())
    assert ours == theirs


def test_section_unknown_names_the_choices():
    with pytest.raises(KeyError, match="cosserat_tracking_ch3_1"):
        published.section("nope")


def test_nrmse_of_known_signal():
    t = np.linspace(0, 1, 1001)
    r = np.sin(2 * np.pi * t)  # range 2
    y = r + 0.1  # constant offset: RMSE 0.1
    assert metrics.nrmse_percent(y, r) == pytest.approx(5.0, rel=1e-9)
    assert metrics.nmae_percent(y, r) == pytest.approx(5.0, rel=1e-9)


def test_metrics_average_over_channels():
    r = np.stack([np.linspace(0, 1, 11), np.linspace(0, 2, 11)], axis=1)
    y = r + np.array([0.1, 0.1])
    # channel errors 10% and 5%
    assert metrics.nrmse_percent(y, r) == pytest.approx(7.5)


def test_metrics_reject_bad_input():
    with pytest.raises(ValueError, match="same shape"):
        metrics.rmse(np.zeros(3), np.zeros(4))
    with pytest.raises(ValueError, match="NaN"):
        metrics.rmse([np.nan, 1.0], [0.0, 1.0])
    with pytest.raises(ValueError, match="zero range"):
        metrics.nrmse_percent([1.0, 1.0], [1.0, 1.0])
