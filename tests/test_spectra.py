"""STFT, order tracks and the Hilbert envelope on synthetic signals of known content."""

from __future__ import annotations

import numpy as np
import pytest

from powertrain_sim.signals.envelope import hilbert_envelope
from powertrain_sim.signals.spectra import StftSettings, order_tracks, spectrogram

FS = 1000.0


def test_chirp_instantaneous_frequency_within_one_bin() -> None:
    t = np.arange(0.0, 4.0, 1 / FS)
    f0, rate = 20.0, 60.0  # Hz, Hz/s: an order-2 line in a start-up run-up
    x = 3.0 * np.sin(2 * np.pi * (f0 * t + rate * t**2 / 2))
    spec = spectrogram(x, FS, unit="rad/s")
    peak = spec.f[np.argmax(spec.amplitude, axis=0)]
    bin_hz = spec.f[1] - spec.f[0]
    assert np.abs(peak - (f0 + rate * spec.t)).max() <= bin_hz
    # amplitude of a sinusoid, in its unit: 3 within the Hann scalloping of the 4x padded FFT
    assert spec.amplitude.max(axis=0) == pytest.approx(3.0, rel=0.02)
    assert spec.db(ref=3.0).max() == pytest.approx(0.0, abs=0.2)


def test_slices_cover_only_whole_windows_and_settings_are_kept() -> None:
    x = np.zeros(1000)
    spec = spectrogram(x, FS, StftSettings(window_s=0.2, overlap=0.5, zero_pad=2), t0=10.0)
    assert (spec.nperseg, spec.hop, spec.nfft) == (200, 100, 400)
    assert spec.t[0] - 0.1 >= 10.0 - 1e-12 and spec.t[-1] + 0.1 <= 10.0 + 1.0
    assert spec.resolution_hz == pytest.approx(5.0)


@pytest.mark.parametrize("kw", [{"window_s": 0.0}, {"overlap": 1.0}, {"overlap": -0.1},
                                {"zero_pad": 0}])
def test_bad_settings_are_refused(kw: dict) -> None:
    with pytest.raises(ValueError):
        StftSettings(**kw)


def test_too_short_signal_is_refused() -> None:
    with pytest.raises(ValueError, match="shorter than the STFT window"):
        spectrogram(np.zeros(50), FS)


def test_order_line_lands_on_its_order() -> None:
    """x = A sin(4 theta) of an engine running up 600 -> 1800 rpm: order 4 reads A, orders
    2 and 6 (absent) read only leakage, and the track's speed is the engine's."""
    t = np.arange(0.0, 3.0, 1 / FS)
    omega = (600.0 + 400.0 * t) * 2 * np.pi / 60
    theta = np.concatenate([[0.0], np.cumsum((omega[1:] + omega[:-1]) / 2 / FS)])
    x = 2.0 * np.sin(4.0 * theta)
    spec = spectrogram(x, FS)
    o2, o4, o6 = order_tracks(spec, t, omega, (2.0, 4.0, 6.0))
    np.testing.assert_allclose(o4.speed_rpm, 600.0 + 400.0 * spec.t, rtol=1e-6)
    assert np.nanmin(o4.amplitude) > 0.97 * 2.0 and np.nanmax(o4.amplitude) < 1.01 * 2.0
    fast = o4.speed_rpm > 900  # orders 2 fr apart, clear of the Hann main lobe
    assert np.nanmax(o2.amplitude[fast]) < 0.05 * 2.0 and np.nanmax(o6.amplitude[fast]) < 0.05 * 2.0


def test_order_above_nyquist_is_empty() -> None:
    t = np.arange(0.0, 2.0, 1 / FS)
    omega = np.full(t.size, 6000 * 2 * np.pi / 60)  # order 6 at 600 Hz > 500 Hz
    (o6,) = order_tracks(spectrogram(np.sin(6 * omega * t), FS), t, omega, (6.0,))
    assert np.isnan(o6.amplitude).all()


def test_hilbert_envelope_of_am_signal() -> None:
    t = np.arange(0.0, 2.0, 1 / FS)
    env_true = 1.0 + 0.5 * np.cos(2 * np.pi * 3.0 * t)  # peak 1.5 at t = 0, 1/3, 2/3, ...
    env = hilbert_envelope(t, env_true * np.cos(2 * np.pi * 80.0 * t))
    inner = (t > 0.2) & (t < 1.8)  # away from the transform's end effects
    assert np.abs(env.envelope[inner] - env_true[inner]).max() < 0.01
    assert env.peak == pytest.approx(1.5, abs=0.01)
    assert min(abs(env.t_peak - k / 3) for k in range(7)) < 2e-3


@pytest.mark.parametrize("n", [8, 255, 256, 1500, 4096])
def test_the_live_hann_window_is_scipys_bit_for_bit(n: int) -> None:
    """The order tracker's window (numpy, no scipy.signal import) is get_window's."""
    from scipy.signal import get_window

    from powertrain_sim.signals.orders import _hann

    assert np.array_equal(_hann(n), get_window("hann", n))
