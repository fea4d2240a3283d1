"""The result of a nominal design: the gain, the delay-free closed loop's poles, the checks."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["NominalDesign", "poles_of"]


@dataclass(frozen=True)
class NominalDesign:
    method: str
    K: np.ndarray
    poles: np.ndarray
    checks: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        return {
            "method": self.method,
            "K": self.K.tolist(),
            "poles": [[float(p.real), float(p.imag)] for p in self.poles],
            "checks": self.checks,
        }


def poles_of(A, B, K):
    """The closed-loop poles, eigenvalues of A - B K."""
    return np.linalg.eigvals(A - B @ K)
