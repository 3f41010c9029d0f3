"""Cubic-spline ascent profile h(V_i), Eqs. (8)-(12), and its parameter sensitivities (B25-B32).

A segment runs from (V_0, h_0, h_0') to (V_f, h_f, h_f'), ' = d/dV_i. The paper's
coefficients (Eqs. 9-12) are those of a cubic Hermite interpolant; with the normalised
velocity s = (V - V_0)/(V_f - V_0) and span W = V_f - V_0 it reads
    h = h_0 H00(s) + W h_0' H10(s) + h_f H01(s) + W h_f' H11(s)
which is what we evaluate (identical to Eq. 8 and better conditioned). The sensitivities of
Appendix B are the Hermite basis functions and their derivatives; the paper's text garbles
Eqs. B26, B28, B30, B32, so they are derived here from Eqs. 8-12 (tests check them against
finite differences).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def _basis(s: np.ndarray) -> tuple[np.ndarray, ...]:
    s2 = s * s
    s3 = s2 * s
    h00 = 2 * s3 - 3 * s2 + 1
    h10 = s3 - 2 * s2 + s
    h01 = -2 * s3 + 3 * s2
    h11 = s3 - s2
    return h00, h10, h01, h11


def _basis_d1(s: np.ndarray) -> tuple[np.ndarray, ...]:
    s2 = s * s
    return 6 * s2 - 6 * s, 3 * s2 - 4 * s + 1, -6 * s2 + 6 * s, 3 * s2 - 2 * s


def _basis_d2(s: np.ndarray) -> tuple[np.ndarray, ...]:
    return 12 * s - 6, 6 * s - 4, -12 * s + 6, 6 * s - 2


@dataclass(frozen=True)
class Segment:
    """One cubic segment of Eq. (8) between two velocity knots (SI: m, m/s, s)."""

    v0: float
    h0: float
    hp0: float
    vf: float
    hf: float
    hpf: float

    def __post_init__(self) -> None:
        if not self.vf > self.v0:
            raise ValueError(f"segment needs V_f > V_0, got V_0={self.v0!r}, V_f={self.vf!r}")

    @property
    def coefficients(self) -> tuple[float, float, float, float]:
        """a, b, c, d of Eqs. (9)-(12)."""
        w = self.vf - self.v0
        dh = self.hf - self.h0
        c = (3 * dh - w * (2 * self.hp0 + self.hpf)) / w**2
        d = (w * (self.hpf + self.hp0) - 2 * dh) / w**3
        return self.h0, self.hp0, c, d

    def _s(self, v: np.ndarray) -> np.ndarray:
        if type(v) is not float:  # a Python float (a guidance step's V_i) stays one: the same IEEE operations
            v = np.asarray(v, dtype=float)
        return (v - self.v0) / (self.vf - self.v0)

    def h(self, v: np.ndarray) -> np.ndarray:
        w = self.vf - self.v0
        b = _basis(self._s(v))
        return self.h0 * b[0] + w * self.hp0 * b[1] + self.hf * b[2] + w * self.hpf * b[3]

    def dh(self, v: np.ndarray) -> np.ndarray:
        """h' = dh/dV (s)."""
        w = self.vf - self.v0
        b = _basis_d1(self._s(v))
        return (self.h0 * b[0] + self.hf * b[2]) / w + self.hp0 * b[1] + self.hpf * b[3]

    def d2h(self, v: np.ndarray) -> np.ndarray:
        """h'' = d^2h/dV^2 (s^2/m)."""
        w = self.vf - self.v0
        b = _basis_d2(self._s(v))
        return (self.h0 * b[0] + self.hf * b[2]) / w**2 + (self.hp0 * b[1] + self.hpf * b[3]) / w

    # Sensitivities to the end point of this segment (h_1, h_1' for segment 1, B25-B28) and to
    # its start point (segment 2 starts at h_1, h_1', B29-B32).
    def sens_end(self, v: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """dh/dh_f, dh/dh_f', dh'/dh_f, dh'/dh_f' (B25-B28 for segment 1)."""
        w = self.vf - self.v0
        s = self._s(v)
        b, b1 = _basis(s), _basis_d1(s)
        return b[2], w * b[3], b1[2] / w, b1[3]

    def sens_start(self, v: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """dh/dh_0, dh/dh_0', dh'/dh_0, dh'/dh_0' (B29-B32 for segment 2)."""
        w = self.vf - self.v0
        s = self._s(v)
        b, b1 = _basis(s), _basis_d1(s)
        return b[0], w * b[1], b1[0] / w, b1[1]


class ProfileBasis:
    """h, h', h'' of any profile with given knots at fixed velocities ``v``: the Hermite basis of
    each segment evaluated once, so that a profile's values are one matrix product per segment
    (what a re-plan's many profiles on one velocity grid share)."""

    def __init__(self, knots: tuple[float, ...], v: np.ndarray) -> None:
        v = np.asarray(v, dtype=float)
        self.knots = knots
        self._mats = []
        for k, (v0, vf) in enumerate(zip(knots[:-1], knots[1:])):
            w = vf - v0
            s = (v - v0) / w
            b, b1, b2 = _basis(s), _basis_d1(s), _basis_d2(s)
            # the point on a knot belongs to the segment on its left (as Profile._pick)
            inside = (v <= vf) if k == 0 else (v > v0) if k == len(knots) - 2 else (v > v0) & (v <= vf)
            if len(knots) == 2:
                inside = np.ones(v.shape, dtype=bool)
            # rows: h, h', h''; columns: the coefficients h_0, h_0', h_f, h_f' of the segment
            mat = np.stack([np.stack([b[0], w * b[1], b[2], w * b[3]], axis=-1),
                            np.stack([b1[0] / w, b1[1], b1[2] / w, b1[3]], axis=-1),
                            np.stack([b2[0] / w**2, b2[1] / w, b2[2] / w**2, b2[3] / w], axis=-1)])
            self._mats.append(np.where(inside[None, :, None], mat, 0.0))

    def junction_sensitivities(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """dh/dh_1, dh/dh_1', dh'/dh_1, dh'/dh_1' at ``v`` of the two-segment profiles with these knots
        (B25-B32: the basis columns of the junction, the same numbers as :meth:`Profile.sensitivities`)."""
        first, second = self._mats
        return (first[0][:, 2] + second[0][:, 0], first[0][:, 3] + second[0][:, 1],
                first[1][:, 2] + second[1][:, 0], first[1][:, 3] + second[1][:, 1])

    def values(self, profile: "Profile") -> np.ndarray:
        """h, h', h'' of ``profile`` (whose knots are ``knots``) at ``v``, rows of a (3, n) array."""
        out = None
        for mat, seg in zip(self._mats, profile.segments):
            part = mat @ np.array([seg.h0, seg.hp0, seg.hf, seg.hpf])
            out = part if out is None else out + part
        return out


@dataclass(frozen=True)
class Profile:
    """A piecewise ascent profile: one or two :class:`Segment` s sharing their knots."""

    segments: tuple[Segment, ...]

    @classmethod
    def two_segment(cls, v0: float, h0: float, hp0: float, v1: float, h1: float, hp1: float,
                    vf: float, hf: float, hpf: float) -> "Profile":
        """Segments 1 and 2 of the paper joined at (V_1, h_1, h_1')."""
        return cls((Segment(v0, h0, hp0, v1, h1, hp1), Segment(v1, h1, hp1, vf, hf, hpf)))

    @classmethod
    def single(cls, v0: float, h0: float, hp0: float, vf: float, hf: float, hpf: float) -> "Profile":
        return cls((Segment(v0, h0, hp0, vf, hf, hpf),))

    @property
    def knots(self) -> tuple[float, ...]:
        return (self.segments[0].v0,) + tuple(seg.vf for seg in self.segments)

    @property
    def v_start(self) -> float:
        return self.segments[0].v0

    @property
    def v_end(self) -> float:
        return self.segments[-1].vf

    def _pick(self, v: np.ndarray, method: str) -> np.ndarray:
        if len(self.segments) == 1:
            return getattr(self.segments[0], method)(v if type(v) is float else np.asarray(v, dtype=float))
        first, second = self.segments
        if type(v) is float:  # one point: only its segment (np.where's pick; NaN takes the second)
            return getattr(first if v <= first.vf else second, method)(v)
        v = np.asarray(v, dtype=float)
        return np.where(v <= first.vf, getattr(first, method)(v), getattr(second, method)(v))

    def h(self, v: np.ndarray) -> np.ndarray:
        return self._pick(v, "h")

    def dh(self, v: np.ndarray) -> np.ndarray:
        return self._pick(v, "dh")

    def d2h(self, v: np.ndarray) -> np.ndarray:
        return self._pick(v, "d2h")

    def sensitivities(self, v: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """dh/dh_1, dh/dh_1', dh'/dh_1, dh'/dh_1' along the whole profile (B25-B32)."""
        v = np.asarray(v, dtype=float)
        first, second = self.segments
        e, s = first.sens_end(v), second.sens_start(v)
        left = v <= first.vf
        return tuple(np.where(left, a, b) for a, b in zip(e, s))  # type: ignore[return-value]

    def sensitivities_start_slope(self, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """dh/dh_0', dh'/dh_0' of a single segment (the terminal phase's free slope h*')."""
        seg = self.segments[0]
        _, dh_dhp, _, dhp_dhp = seg.sens_start(np.asarray(v, dtype=float))
        return dh_dhp, dhp_dhp
