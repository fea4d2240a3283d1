"""Nominal gains for the delay-free plant: the given gain, LQR, pole placement, LMI regions."""

from design.nominal.gains import NominalDesign, nominal_design

__all__ = ["NominalDesign", "nominal_design"]
