"""The wheel's parameters (simulator.params): the nominal wheel and its tabulated profile
(:class:`WheelParams`) and its tread defects: multi-layer metal scales (:class:`ScaleDefect`,
built of superellipse :class:`LayerParams`) and wheel flats (:class:`FlatDefect`), told apart by
their ``kind`` in the :data:`Defect` union.
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field, model_validator

from simulator.params_base import _Model, _q


class LayerParams(_Model):
    """One superellipse layer of a metal scale, relative to the scale's length (eq. 7)."""

    half_length: float = _q(0.5, "L", "half-length b_Pk as a fraction of the scale length L", gt=0)
    centre: float = _q(
        0.0,
        "L",
        "centre offset Z_CPk0 as a fraction of L; negative towards the end of the scale that "
        "meets the rail first",
    )
    height: float = _q(1.0, "-", "relative height α_k (scaled together to reach h_max)", ge=0)
    n_z: float = _q(2.0, "-", "exponent n_ZPk along the scale", gt=0)
    n_x: float = _q(2.0, "-", "exponent n_XPk of the height (outer exponent 1/n_X)", gt=0)


def _default_layers() -> tuple[LayerParams, ...]:
    return (
        # base layer: the whole scale length, on the chord AB; n_x = 1 makes it a parabola,
        # the wheel arc's own shape, so that it carries the sagitta (docs/model.md)
        LayerParams(half_length=0.50, centre=0.00, height=1.0, n_z=2.0, n_x=1.0),
        # upper layers towards the end that was the rear of the skid contact (negative Z_CP,
        # the end that meets the rail first when the wheel runs on in the skid's direction)
        LayerParams(half_length=0.34, centre=-0.04, height=0.6, n_z=2.0, n_x=2.0),
        LayerParams(half_length=0.18, centre=-0.08, height=0.5, n_z=2.0, n_x=2.0),
    )


class ScaleDefect(_Model):
    """A multi-layer metal scale on the tread (eqs 7–13 of the scale paper, corrected)."""

    kind: Literal["scale"] = "scale"
    height: float = _q(2.0e-3, "m", "maximum height h_max above the nominal radius", gt=0)
    length: float = _q(0.100, "m", "length L = 2·b_P1 along the tread", gt=0)
    angle: float = _q(
        0.0,
        "rad",
        "wheel rotation from the start until the scale's centre C_P is at the bottom",
        ge=0,
    )
    layers: tuple[LayerParams, ...] = Field(default_factory=_default_layers, min_length=1)
    n_zc: float = _q(4.0, "-", "exponent nzc of the alignment function Φ (eq. 12)", gt=0)
    n_points: int = _q(201, "-", "points N_P of the quadratic profile over the scale (eqs 3–6)")

    @model_validator(mode="after")
    def _base_layer_spans_scale(self) -> ScaleDefect:
        if self.n_points < 3 or self.n_points % 2 == 0:
            raise ValueError("n_points must be odd and at least 3 (quadratic elements)")
        if abs(self.layers[0].half_length - 0.5) > 1e-12 or self.layers[0].centre != 0.0:
            raise ValueError("layer 1 spans the whole scale: half_length 0.5, centre 0")
        if not any(layer.height > 0 for layer in self.layers):
            raise ValueError("at least one layer needs a relative height above 0")
        return self


class FlatDefect(_Model):
    """A wheel flat: fresh (sharp chord) or worn (rounded, depth L²/16R)."""

    kind: Literal["flat"] = "flat"
    length: float = _q(0.060, "m", "flat length L along the tread", gt=0)
    shape: Literal["fresh", "worn"] = Field(
        "worn", description="'fresh': sharp-edged chord; 'worn': rounded, depth L²/(16·R_W)"
    )
    angle: float = _q(
        0.0, "rad", "wheel rotation from the start until the flat's centre is down", ge=0
    )


Defect = Annotated[ScaleDefect | FlatDefect, Field(discriminator="kind")]


class WheelParams(_Model):
    """Nominal wheel and its defects."""

    r_w: float = _q(0.495, "m", "nominal wheel radius R_W", gt=0.2, lt=0.7)
    defects: tuple[Defect, ...] = Field(default=(), description="scales and flats on the tread")
    representation: Literal["exact", "fourier"] = Field(
        "exact",
        description="'exact': the generated profile; 'fourier': truncated to n_harmonics "
        "as in the paper (NH = 401)",
    )
    n_harmonics: int = _q(401, "-", "harmonics of the Fourier representation", ge=1)
    table_points: int = _q(
        2**17,
        "-",
        "points of the tabulated radius over one revolution (uniform in θ)",
        ge=1024,
        multiple_of=256,
    )
