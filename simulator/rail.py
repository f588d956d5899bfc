"""The rail surface along the track: dipped welds, random irregularity and the initial bending
of the rail between sleepers (down positive).

The contact reads the surface from a table at ``TrackParams.rail_profile_step`` spacing (1 mm),
from the first to the last sleeper. A depression r(x) > 0 lowers the rail top: the penetration
becomes δ = z_1 − w(x) − r(x) + g.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from simulator.params import DippedWeld, RailBending, Roughness, TrackParams

FloatArray = NDArray[np.float64]


def dipped_weld(x: FloatArray, weld: DippedWeld) -> FloatArray:
    """Depression of a dipped weld: (d/2)·(1 − cos(2π·s/L)) for |s| ≤ L/2, s = x − x_weld [m].

    The rounded dip of a weld or joint (cf. Jenkins et al. 1974, Railway Engineering Journal 3,
    2–16, who describe it by its dip angle; here by depth and length).
    """
    s = x - weld.position
    inside = np.abs(s) <= weld.length / 2
    return np.where(inside, 0.5 * weld.depth * (1 + np.cos(2 * np.pi * s / weld.length)), 0.0)


def rail_bending(x: FloatArray, bending: RailBending, l_sl: float) -> FloatArray:
    """Initial sag of the rail between sleepers: (d/2)·(1 − cos(2π·x/l_sl)) [m].

    x from sleeper 1; zero with zero slope over every sleeper, d at mid-bay: the shape of a rail
    bent permanently (or rolled with a sag) between its supports, periodic at the sleeper
    spacing, so that a wheel meets it at the sleeper-passing frequency V/l_sl.
    """
    return 0.5 * bending.depth * (1 - np.cos(2 * np.pi * x / l_sl))


def roughness_spectrum(omega: FloatArray, roughness: Roughness) -> FloatArray:
    """One-sided spectral density S(Ω) = A_v·Ω_c²/((Ω² + Ω_r²)(Ω² + Ω_c²)) [m²/(rad/m)]."""
    w2 = omega**2
    return (
        roughness.a_v
        * roughness.omega_c**2
        / ((w2 + roughness.omega_r**2) * (w2 + roughness.omega_c**2))
    )


def random_irregularity(n: int, step: float, roughness: Roughness) -> FloatArray:
    """A random profile with the spectrum S(Ω) at x = 0, step, …, (n − 1)·step [m].

    Spectral representation Σ √(2·S(Ω_k)·ΔΩ)·cos(Ω_k·x + φ_k) (Shinozuka & Jan 1972, J. Sound
    Vib. 25, 111–128) over the wavenumbers of a discrete Fourier transform at least four longest
    wavelengths long, between the band's limits, with random phases φ_k from ``roughness.seed``;
    summed by an inverse FFT. Its variance is Σ S(Ω_k)·ΔΩ ≈ ∫S dΩ over the band.
    """
    m = 1 << int(np.ceil(np.log2(max(n, 4 * roughness.wavelength_max / step))))
    d_omega = 2 * np.pi / (m * step)
    omega = np.arange(m // 2 + 1, dtype=np.float64) * d_omega
    band = (omega >= 2 * np.pi / roughness.wavelength_max) & (
        omega <= 2 * np.pi / roughness.wavelength_min
    )
    amplitude = np.zeros_like(omega)
    amplitude[band] = np.sqrt(2 * roughness_spectrum(omega[band], roughness) * d_omega)
    phase = np.random.default_rng(roughness.seed).uniform(0, 2 * np.pi, len(omega))
    spectrum = 0.5 * m * amplitude * np.exp(1j * phase)
    return np.fft.irfft(spectrum, n=m)[:n]


def rail_surface(track: TrackParams) -> tuple[FloatArray, float]:
    """The rail's depression at x = 0, step, 2·step, … over the track, and the step [m]."""
    n = int(np.ceil(track.length / track.rail_profile_step)) + 1
    x = np.arange(n, dtype=np.float64) * track.rail_profile_step
    table = np.zeros(n)
    for weld in track.dipped_welds:
        table += dipped_weld(x, weld)
    if track.roughness is not None:
        table += random_irregularity(n, track.rail_profile_step, track.roughness)
    if track.rail_bending is not None:
        table += rail_bending(x, track.rail_bending, track.l_sl)
    return table, track.rail_profile_step
