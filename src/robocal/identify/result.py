"""The value an identification returns: estimate, uncertainty, conditioning, residuals."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from robocal.identify.parameters import is_length
from robocal.io import robot_to_dict
from robocal.model.chain import SerialChain

__all__ = ["IdentificationResult"]


@dataclass(frozen=True, eq=False)
class IdentificationResult:
    """Outcome of an identification.

    Attributes
    ----------
    names : tuple of str
        Identified parameters.
    nominal, value, std : ndarray of shape (n_params,)
        Nominal value, estimate and its standard deviation — mm or radians.
    covariance : ndarray of shape (n_params, n_params)
        Covariance of the estimate.
    robot : SerialChain
        The calibrated robot (nominal with the estimates substituted).
    condition_number : float
        Of the unweighted, unscaled observation matrix (the paper's figure).
    scaled_condition_number : float
        Of the weighted, column-equilibrated matrix (what decides identifiability).
    residuals : ndarray of shape (n_equations,)
        Measured minus predicted coordinates at the estimate — mm.
    n_equations : int
        Number of measured scalar coordinates used.
    std_from : {"sigma", "residuals"}
        Whether ``std`` comes from the given sigma or from the residual scatter.
    reduced_chi2 : float or None
        Weighted residual sum of squares per degree of freedom, when sigma is given
        (≈ 1 when the sigma is right).
    """

    names: tuple[str, ...]
    nominal: NDArray[np.float64]
    value: NDArray[np.float64]
    std: NDArray[np.float64]
    covariance: NDArray[np.float64]
    robot: SerialChain
    condition_number: float
    scaled_condition_number: float
    residuals: NDArray[np.float64]
    n_equations: int
    std_from: Literal["sigma", "residuals"]
    reduced_chi2: float | None

    @property
    def rms_residual(self) -> float:
        """Root mean square of the residuals — mm."""
        return float(np.sqrt(np.mean(self.residuals**2)))

    @property
    def correlation(self) -> NDArray[np.float64]:
        """Correlation matrix of the estimate, shape (n_params, n_params)."""
        return self.covariance / np.outer(self.std, self.std)

    def file_units(self) -> list[dict[str, Any]]:
        """Parameters in file units (mm, degrees) as RESULT.json lists them."""
        n = self.robot.n_joints
        rows = []
        for name, nom, val, sd in zip(self.names, self.nominal, self.value, self.std, strict=True):
            f = 1.0 if is_length(name, n) else float(np.degrees(1.0))
            rows.append({"name": name, "nominal": nom * f, "value": val * f, "std": sd * f})
        return rows

    def to_dict(self) -> dict[str, Any]:
        """RESULT.json (INTERFACE.md), with a few extra keys."""
        return {
            "robot": robot_to_dict(self.robot),
            "parameters": [
                {k: (v if k == "name" else float(v)) for k, v in row.items()}
                for row in self.file_units()
            ],
            "condition_number": self.condition_number,
            "scaled_condition_number": self.scaled_condition_number,
            "rms_residual": self.rms_residual,
            "n_equations": self.n_equations,
            "std_from": self.std_from,
            "reduced_chi2": self.reduced_chi2,
            "correlation": np.round(self.correlation, 6).tolist(),
        }
