r"""Dimensional parameters of the flyer-wake model and the dimensionless groups they set.

The defaults are the experimental ("E") values of the paper's appendix table
(flapping foils in water, CGS units).  Every dimensionless group is computed from
them, never copied: the table's printed values are claims checked in the errata.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

from ..numerics.validate import positive

__all__ = ["DimensionalParameters"]


@dataclass(frozen=True)
class DimensionalParameters:
    r"""Dimensional parameters (CGS units) of a flapping flyer in a fluid.

    Parameters
    ----------
    rho : float
        Fluid density :math:`\rho` in :math:`\mathrm{g\,cm^{-3}}`.
    mu : float
        Dynamic viscosity :math:`\mu` in :math:`\mathrm{g\,cm^{-1}\,s^{-1}}`.
    mass : float
        Flyer mass :math:`M` [g].
    chord, span : float
        Chord :math:`c` and span :math:`s` [cm].
    amplitude : float
        Peak-to-peak flapping amplitude :math:`A` [cm].
    frequency : float
        Flapping frequency :math:`f` [Hz].
    tau : float
        Wake decay time :math:`\tau` [s].
    C_T, C_D : float
        Thrust and skin-friction drag coefficients.
    initial_gap : float or None
        Initial gap :math:`d(0)` [cm] between neighbours; optional (the table gives none).

    Raises
    ------
    ValueError
        If any value is non-positive or non-finite; the message names the argument.
    """

    rho: float = 1.0
    mu: float = 0.01
    mass: float = 20.0
    chord: float = 4.0
    span: float = 8.0
    amplitude: float = 3.0
    frequency: float = 2.5
    tau: float = 0.5
    C_T: float = 1.0
    C_D: float = 10.0
    initial_gap: float | None = None

    def __post_init__(self):
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name == "initial_gap" and value is None:
                continue
            object.__setattr__(self, f.name, positive(f.name, value))

    # -- derived dimensional quantities -------------------------------------------------
    @property
    def nu(self) -> float:
        r"""Kinematic viscosity :math:`\nu = \mu/\rho` in :math:`\mathrm{cm^2\,s^{-1}}`."""
        return self.mu / self.rho

    @property
    def U_star(self) -> float:
        r"""Speed scale :math:`U^* = (\pi^2 C_T A^2 f^2 \sqrt{\rho c/\mu}/(2C_D))^{2/3}` in :math:`\mathrm{cm\,s^{-1}}`.

        It is the speed at which the period-averaged thrust of a solo flyer flapping with
        :math:`V=\pi A f\cos 2\pi f t` balances the drag.
        """
        return (math.pi**2 * self.C_T * self.amplitude**2 * self.frequency**2
                * math.sqrt(self.rho * self.chord / self.mu) / (2 * self.C_D)) ** (2 / 3)

    # -- dimensionless groups -----------------------------------------------------------
    @property
    def gamma(self) -> float:
        r""":math:`\gamma = s (C_T\mu/f)^{1/3}(\pi C_D A\rho c)^{2/3}/(2^{4/3}M)`, from its definition."""
        return (self.span * (self.C_T * self.mu / self.frequency) ** (1 / 3)
                * (math.pi * self.C_D * self.amplitude * self.rho * self.chord) ** (2 / 3)
                / (2 ** (4 / 3) * self.mass))

    @property
    def gamma_from_groups(self) -> float:
        r""":math:`\gamma` again, from :math:`\mathrm{Re}_f`, Wo and :math:`M^*` (an independent route)."""
        return ((self.C_D**2 * self.C_T) ** (1 / 3) * self.Re_f ** (2 / 3)
                / (self.Wo**2 * self.M_star) * (math.pi**5 / 2) ** (1 / 3))

    @property
    def chi(self) -> float:
        r"""Wake persistence :math:`\chi = \tau f`."""
        return self.tau * self.frequency

    @property
    def Re_f(self) -> float:
        r"""Flapping Reynolds number :math:`\mathrm{Re}_f = \rho A f c/\mu` (the printed definition)."""
        return self.rho * self.amplitude * self.frequency * self.chord / self.mu

    @property
    def M_star(self) -> float:
        r"""Mass ratio :math:`M^* = M/(\rho c^2 s)`."""
        return self.mass / (self.rho * self.chord**2 * self.span)

    @property
    def Wo(self) -> float:
        r"""Womersley number :math:`\mathrm{Wo} = c\sqrt{2\pi f/\nu}`."""
        return self.chord * math.sqrt(2 * math.pi * self.frequency / self.nu)

    @property
    def d0(self) -> float:
        r"""Dimensionless initial gap :math:`\tilde d_0 = d(0) f/U^*`.

        Raises
        ------
        ValueError
            If ``initial_gap`` was not given.
        """
        if self.initial_gap is None:
            raise ValueError("initial_gap was not given; construct DimensionalParameters(initial_gap=...) in cm")
        return self.initial_gap * self.frequency / self.U_star

    def dimensionless_gap(self, gap_cm: float) -> float:
        """Convert a gap in cm to the dimensionless gap ``gap * f / U_star``."""
        return positive("gap_cm", gap_cm) * self.frequency / self.U_star

    def table(self) -> list[tuple[str, str, float, str]]:
        r"""Rows ``(symbol, meaning, value, unit)`` of the dimensional and dimensionless table.

        Symbols, formulas in the meanings and units are LaTeX math (``\rho``, ``\mathrm{g\,cm^{-3}}``),
        to be shown between dollar signs; a dimensionless quantity has the unit ``"1"``.
        """
        rows = [
            (r"\rho", "fluid density", self.rho, r"\mathrm{g\,cm^{-3}}"),
            (r"\mu", "dynamic viscosity", self.mu, r"\mathrm{g\,cm^{-1}\,s^{-1}}"),
            (r"\nu", r"kinematic viscosity $\mu/\rho$", self.nu, r"\mathrm{cm^2\,s^{-1}}"),
            ("M", "flyer mass", self.mass, r"\mathrm{g}"),
            ("c", "chord", self.chord, r"\mathrm{cm}"),
            ("s", "span", self.span, r"\mathrm{cm}"),
            ("A", "peak-to-peak amplitude", self.amplitude, r"\mathrm{cm}"),
            ("f", "flapping frequency", self.frequency, r"\mathrm{Hz}"),
            (r"\tau", "wake decay time", self.tau, r"\mathrm{s}"),
            ("U^*", "speed scale", self.U_star, r"\mathrm{cm\,s^{-1}}"),
            ("C_T", "thrust coefficient", self.C_T, "1"),
            ("C_D", "drag coefficient", self.C_D, "1"),
            (r"\chi", r"$\tau f$", self.chi, "1"),
            ("M^*", r"$M/(\rho c^2 s)$", self.M_star, "1"),
            (r"\mathrm{Re}_f", r"$\rho A f c/\mu$", self.Re_f, "1"),
            (r"\mathrm{Wo}", r"$c\,(2\pi f/\nu)^{1/2}$", self.Wo, "1"),
            (r"\gamma", "from its definition", self.gamma, "1"),
            (r"\gamma", r"from $\mathrm{Re}_f$, $\mathrm{Wo}$, $M^*$", self.gamma_from_groups, "1"),
        ]
        if self.initial_gap is not None:
            rows.append((r"d_0", r"$d(0)\,f/U^*$", self.d0, "1"))
        return rows
