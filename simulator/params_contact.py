"""The wheel–rail contact's parameters (simulator.params): :class:`ContactParams`, the Hertz
normal law (or the trajectory and half-space laws), the contact damping, the contact line's
discretisation and the friction law (Appendix A of the scale paper).
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from simulator.params_base import _Model, _q


class ContactParams(_Model):
    """Wheel–rail line contact: Hertz normal law, damping, friction (Appendix A)."""

    e_w: float = _q(210e9, "Pa", "elastic modulus of the wheel", gt=0)
    nu_w: float = _q(0.30, "-", "Poisson's ratio of the wheel", gt=-1, lt=0.5)
    wheel_transverse_radius: float | None = _q(
        None, "m", "transverse radius of the wheel tread; None: conical tread (infinite)", gt=0
    )
    c_h: float | None = _q(
        None,
        "N/m^1.5",
        "Hertz constant of F = C_H·δ^1.5; None: from E, ν, the wheel radius, the tread and the "
        "rail crown radius (exact Hertz theory, docs/model.md)",
        gt=0,
    )
    law: Literal["line", "trajectory", "halfspace"] = Field(
        "halfspace",
        description=(
            "normal contact law: 'line' (the paper's distributed contact on the raw tread), "
            "'trajectory' (a Hertz spring along the wheel centre's trajectory) or 'halfspace' "
            "(the elastic half-space's non-Hertzian contact, fitted per rotation); "
            "simulator/contact_laws.py, docs/validation.md"
        ),
    )
    damping_law: Literal["flores", "lankarani_nikravesh", "none"] = Field(
        "flores",
        description=(
            "hysteretic contact damping: 'flores' (Flores et al. 2011, χ = 8(1−e)/(5e)), "
            "'lankarani_nikravesh' (1990, χ = 3(1−e²)/4) or 'none'"
        ),
    )
    restitution: float = _q(0.65, "-", "coefficient of restitution e", gt=0, le=1)
    penetration_velocity_max: float = _q(
        10.0, "m/s", "maximal penetration velocity (the damping law's reference velocity)", gt=0
    )
    contact_length: float = _q(
        0.100, "m", "length of the contact line; lengthened where a defect needs it", gt=0
    )
    element_length_max: float = _q(1.0e-4, "m", "largest contact element length", gt=0)
    n_elements_min: int = _q(1000, "-", "fewest contact elements over the contact line", ge=10)
    round_tread_merge: int = _q(
        1,
        "-",
        "contact elements integrated as one where the wheel is round under the whole contact "
        "line and the rail smooth (1: never); the fast path merges 6",
        ge=1,
    )
    mu_x0: float = _q(0.14, "-", "friction coefficient at zero slip", ge=0)
    mu_x: float = _q(0.11, "-", "friction coefficient at large slip", ge=0)
    gamma_v: float = _q(-2.5, "s/m", "decay rate of friction with slip speed", le=0)
    k_s: float = _q(800.0, "s/m", "slope of the regularised sign of the slip speed", gt=0)
    friction_regularisation: Literal["atan", "tanh"] = Field(
        "atan",
        description="regularised sign of the slip speed: (2/π)·atan(k_s·v_s) or tanh(k_s·v_s)",
    )
