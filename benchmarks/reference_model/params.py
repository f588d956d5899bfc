"""Parameters of the second model (SI units), defaults from the scale paper's Appendix A.

Only the values are shared with the project's simulator (both read Table A1); the way they are
used differs (see the package docstring).
"""

from __future__ import annotations

from dataclasses import dataclass

G = 9.81
"""Gravity [m/s²]."""


def series(*k: float) -> float:
    """Stiffness of springs in series."""
    return 1.0 / sum(1.0 / x for x in k)


ROADBED_K = (150e6, 160e6, 170e6, 180e6)
"""Table A1: k_s34, k_s23, k_s12, k_s01 [N/m], sleeper → ground."""
ROADBED_C = (50e3, 60e3, 70e3, 90e3)
"""Table A1: c_s34, c_s23, c_s12, c_s01 [N·s/m]."""


def roadbed_equivalent() -> tuple[float, float]:
    """One spring-dashpot for the paper's four roadbed Kelvin–Voigt links in series.

    Stiffness: the series stiffness (41.1 MN/m). Damping: the low-frequency equivalent of
    Kelvin–Voigt links in series, c = k_eq² Σ c_i / k_i² (16.5 kN·s/m; from the compliance
    Σ 1/(k_i + iωc_i) to first order in ω). Used by :func:`single_spring_roadbed`.
    """
    k_eq = series(*ROADBED_K)
    c_eq = k_eq**2 * sum(c / k**2 for k, c in zip(ROADBED_K, ROADBED_C, strict=True))
    return k_eq, c_eq


def two_level_roadbed() -> dict[str, float]:
    """One roadbed mass per sleeper (Zhai-type: sleeper → ballast mass → ground): the default.

    The paper's chain (ballast 200 kg, subballast 465 kg, soil 800 kg on k_s34 … k_s01) reduced
    by its static deflection shape (Rayleigh): the top link k_s34, c_s34 joins the sleeper to a
    ballast mass of 473 kg (the chain's kinetic energy in its static shape, 250 kg at the
    sleeper, carried by a mass moving 0.726 of the sleeper's deflection); the lower three links
    in series join it to the ground (56.5 MN/m; their low-frequency equivalent damping
    k_eq² Σ c_i / k_i² = 24.1 kN·s/m). The static stiffness is the chain's (41.1 MN/m); the
    shear links between neighbouring sleepers are left out.
    """
    k_low = series(*ROADBED_K[1:])
    c_low = k_low**2 * sum(c / k**2 for k, c in zip(ROADBED_K[1:], ROADBED_C[1:], strict=True))
    shape = [sum(1 / k for k in ROADBED_K[i:]) / sum(1 / k for k in ROADBED_K) for i in (1, 2, 3)]
    m_eff = sum(m * r**2 for m, r in zip((200.0, 465.0, 800.0), shape, strict=True))
    return {
        "k_ballast": ROADBED_K[0],
        "c_ballast": ROADBED_C[0],
        "m_ballast": m_eff / shape[0] ** 2,
        "k_subgrade": k_low,
        "c_subgrade": c_low,
    }


_ROADBED = two_level_roadbed()


@dataclass(frozen=True)
class TrackParams:
    """One rail on discrete sleepers: Euler–Bernoulli rail by sine series (Rayleigh–Ritz)."""

    e_rail: float = 206e9  # [Pa]
    i_rail: float = 3.54e-5  # [m⁴] vertical bending (Table A1's J_RY)
    m_rail: float = 65.0  # [kg/m]
    sleeper_spacing: float = 0.5435  # [m]
    n_sleepers: int = 32  # modelled sleepers; the beam's simply supported ends half a bay out
    k_pad: float = 140e6  # [N/m]
    c_pad: float = 45e3  # [N·s/m]
    m_sleeper: float = 140.0  # [kg] half sleeper (one rail)
    k_ballast: float = _ROADBED["k_ballast"]  # [N/m] sleeper to ballast mass
    c_ballast: float = _ROADBED["c_ballast"]
    m_ballast: float = _ROADBED["m_ballast"]  # [kg] 0: the sleeper on one spring-dashpot
    k_subgrade: float = _ROADBED["k_subgrade"]  # [N/m] ballast mass to ground
    c_subgrade: float = _ROADBED["c_subgrade"]
    terms_per_bay: int = 6  # sine terms per sleeper bay
    cutoff_hz: float = 6000.0  # complex modes kept (|λ| ≤ 2π·cutoff); the rest quasi-static
    table_step: float = 0.004  # [m] tables of the mode shapes along the rail

    @property
    def length(self) -> float:
        return self.n_sleepers * self.sleeper_spacing

    @property
    def n_terms(self) -> int:
        return self.terms_per_bay * self.n_sleepers

    def sleeper_x(self) -> list[float]:
        return [(j + 0.5) * self.sleeper_spacing for j in range(self.n_sleepers)]

    def scaled(self, factor: float) -> TrackParams:
        """The track with pad and ballast stiffnesses and dampings times ``factor``."""
        from dataclasses import replace

        return replace(
            self,
            k_subgrade=self.k_subgrade * factor,
            c_subgrade=self.c_subgrade * factor,
            k_pad=self.k_pad * factor,
            c_pad=self.c_pad * factor,
            k_ballast=self.k_ballast * factor,
            c_ballast=self.c_ballast * factor,
        )


@dataclass(frozen=True)
class VehicleParams:
    """One wheel: unsprung mass, primary suspension, sprung mass carrying the static load."""

    static_load: float = 100e3  # [N]
    m_unsprung: float = 750.0  # [kg] Table A1: m_bg1 + m_bg2 (½ wheelset)
    k_primary: float = 6.5e6  # [N/m] Table A1: k_bg23
    c_primary: float = 50e3  # [N·s/m] Table A1: c_bg2
    m_contact: float = 0.0  # [kg] > 0: Table A1's mass in contact (110) on the wheel's stiffness
    k_wheel: float = 5e9  # [N/m] Table A1: k_bg12
    c_wheel: float = 44.2e3  # [N·s/m] Table A1: c_bg1

    @property
    def m_sprung(self) -> float:
        m = self.static_load / G - self.m_unsprung
        if m <= 0:
            raise ValueError(f"static_load: {self.static_load} N is below the unsprung weight")
        return m


@dataclass(frozen=True)
class ContactParams:
    """Hertz point contact (Johnson 1985): wheel rolling radius, rail crown radius, materials."""

    e_wheel: float = 210e9
    nu_wheel: float = 0.3
    e_rail: float = 206e9
    nu_rail: float = 0.3
    rail_crown_radius: float = 0.30  # [m] R65 head


def single_spring_roadbed() -> TrackParams:
    """The track with the roadbed as one spring-dashpot per sleeper and no roadbed mass (tried
    first; its pad-load histories after a strike ring unlike the paper's three-layer roadbed:
    docs/detector.md, "The second model")."""
    k_eq, c_eq = roadbed_equivalent()
    return TrackParams(
        k_ballast=k_eq, c_ballast=c_eq, m_ballast=0.0, k_subgrade=0.0, c_subgrade=0.0
    )
