"""Payload of coefficient lambda fused with the last link (Eqs. 5, 14 and 16)."""

from __future__ import annotations

from dataclasses import dataclass, field, replace
import math

import numpy as np
import pinocchio as pin

from ffsm_analysis.model.description import ModelError, check_inertia
from ffsm_analysis.model.geometry import Shape

TRIANGLE_TOLERANCE = 0.01


class PayloadError(ModelError):
    """Non-physical payload specification; the message names the field."""


def check_coefficient(lam: float, field: str = 'lambda', positive: bool = False) -> float:
    """A payload coefficient lambda (Eq. 5's lambda m_load), checked: the one place.

    Finite and >= 0 (> 0 with ``positive``); > 1 asks beyond the nominal payload.  Raises
    :class:`PayloadError` naming ``field``.
    """
    try:
        if isinstance(lam, bool):
            raise TypeError(lam)
        v = float(lam)
    except (TypeError, ValueError) as exc:
        raise PayloadError(f'{field}: expected a number, got {lam!r}') from exc
    if not (math.isfinite(v) and (v > 0.0 if positive else v >= 0.0)):
        raise PayloadError(f'{field}: payload coefficient must be finite and '
                           f'{">" if positive else ">="} 0, got {v}')
    return v


@dataclass
class Payload:
    """Nominal payload (m_load, I_load, p_load) and the coefficient functions c(lambda) of Eq. 14.

    ``principal_inertia`` are the principal moments of I_load about the payload CoM (kg m^2),
    ``rotation`` the payload principal axes in the last link's frame Sigma_n, ``com`` = p_load
    (m, in Sigma_n).  ``coefficients[k]`` holds the polynomial coefficients of c_k(lambda) in
    ascending powers: the case study's ``c = [0.035 l + 0.956 l^3, l, 0.035 l + 0.956 l^3]`` is
    ``[[0, 0.035, 0, 0.956], [0, 1], [0, 0.035, 0, 0.956]]``.

    ``frame`` names the model frame the payload was *given* in (echoed in results as
    ``payload_frame``); ``com`` and ``rotation`` are always stored in Sigma_n.  A payload given
    in another frame attached to the last link (the end effector, a tool frame) is converted by
    :meth:`FreeFloatingManipulator.payload_in_last_link` (or :meth:`expressed_in`).
    """

    mass: float
    principal_inertia: np.ndarray
    com: np.ndarray
    rotation: np.ndarray = field(default_factory=lambda: np.eye(3))
    coefficients: tuple[np.ndarray, np.ndarray, np.ndarray] = field(
        default_factory=lambda: (np.array([0.0, 1.0]),) * 3)
    frame: str = ''
    # Issue #30: the payload's collision shape in the payload frame (origin at ``com``, axes
    # ``rotation``); it stays while lambda scales mass and inertia.  None: no geometry.
    shape: Shape | None = None

    def __post_init__(self) -> None:
        self.mass = float(self.mass)
        if not np.isfinite(self.mass) or self.mass < 0.0:
            raise PayloadError(f'payload.nominal_mass: must be finite and >= 0, got {self.mass}')
        self.principal_inertia = _vec(self.principal_inertia, 3, 'payload.principal_inertia')
        if np.any(self.principal_inertia < 0.0):
            raise PayloadError('payload.principal_inertia: principal moments must be >= 0, got '
                               f'{self.principal_inertia.tolist()}')
        self.com = _vec(self.com, 3, 'payload.com')
        self.rotation = np.asarray(self.rotation, dtype=float)
        if (self.rotation.shape != (3, 3) or not np.all(np.isfinite(self.rotation))
                or not np.allclose(self.rotation @ self.rotation.T, np.eye(3), atol=1e-6)
                or np.linalg.det(self.rotation) < 0.0):
            raise PayloadError('payload.orientation: must be a proper rotation')
        coeffs = tuple(np.atleast_1d(np.asarray(c, dtype=float)) for c in self.coefficients)
        if len(coeffs) != 3:
            raise PayloadError('payload.coefficients: need one polynomial per principal axis')
        for k, c in zip('xyz', coeffs, strict=False):
            if c.ndim != 1 or c.size == 0 or not np.all(np.isfinite(c)):
                raise PayloadError(f'payload.coeff_{k}: expected a non-empty list of finite '
                                   'polynomial coefficients')
        self.coefficients = coeffs
        self.check_up_to(1.0)

    def check_up_to(self, lambda_upper: float) -> Payload:
        """The scaled payload is a physical body for every lambda in (0, ``lambda_upper``].

        Checked on 100 steps per unit of lambda: c(lambda) >= 0 and the triangle inequality of
        the scaled principal moments (a search with ``lambda_upper`` > 1 extrapolates c).  A 1 %
        tolerance admits the paper's own c(lambda), which misses the triangle inequality by
        0.53 % for lambda < 0.0144 (2 * 0.035 * 1.08e6 = 75600 < 76000).
        """
        upper = float(lambda_upper)
        grid = np.linspace(0.0, upper, int(np.ceil(100 * max(upper, 1.0))) + 1)
        cg = np.array([self.c_of(lam) for lam in grid])
        if np.any(cg < -1e-12):
            raise PayloadError(f'payload.coeff_*: c(lambda) must be >= 0 on [0, {upper:g}]')
        if self.mass > 0.0:
            for lam, c in zip(grid[1:], cg[1:], strict=False):
                moments = c * self.principal_inertia
                s = np.sort(moments)
                if s[0] + s[1] < s[2] * (1 - TRIANGLE_TOLERANCE):
                    raise PayloadError(
                        f'payload: c(lambda) * principal_inertia = {moments.tolist()} at '
                        f'lambda = {lam:.2f} violates the triangle inequality')
        return self

    def expressed_in(self, placement: pin.SE3, frame: str) -> Payload:
        """The same body in Sigma_n, reading ``com``/``rotation`` in a frame F named ``frame``.

        ``placement`` is F's pose in Sigma_n: ``p_n = R_F p_F + t_F`` and ``R_n = R_F R_L``
        (the principal moments do not change).
        """
        return replace(self, com=placement.act(np.asarray(self.com, dtype=float)),
                       rotation=placement.rotation @ self.rotation, frame=str(frame))

    def c_of(self, lam: float) -> np.ndarray:
        """Coefficient vector c(lambda) of Eq. 14."""
        # Horner's rule in the order of numpy.polynomial.polynomial.polyval (the same bits),
        # on Python floats: the line search calls this once per tracking run.
        x = float(lam)
        out = []
        for c in self.coefficients:
            acc = 0.0
            for ck in reversed(c.tolist()):
                acc = ck + acc * x
            out.append(acc)
        return np.array(out)

    def mass_of(self, lam: float) -> float:
        """Payload mass lambda * m_load (kg), Eq. 14/16."""
        return lam * self.mass

    def inertia_matrix_of(self, lam: float) -> np.ndarray:
        """Payload inertia about its CoM in Sigma_n: R_L diag(c(lambda) I_principal) R_L^T."""
        return self.rotation @ np.diag(self.c_of(lam) * self.principal_inertia) @ self.rotation.T

    def inertia_of(self, lam: float) -> pin.Inertia | None:
        """Spatial inertia of the payload at coefficient lambda in Sigma_n (None if massless)."""
        m = self.mass_of(lam)
        if m <= 0.0:
            return None
        return pin.Inertia(m, self.com, self.inertia_matrix_of(lam))


def _vec(value: object, n: int, name: str) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.shape != (n,) or not np.all(np.isfinite(arr)):
        raise PayloadError(f'{name}: expected {n} finite numbers, got {value!r}')
    return arr


def composite_body(m_n: float, p_n: np.ndarray, i_n: np.ndarray,
                   m_l: float, p_l: np.ndarray, i_l: np.ndarray) -> pin.Inertia:
    """Composite rigid body of link n and payload, Eq. 5 (parallel-axis theorem).

    Inputs are masses, CoMs in Sigma_n and inertia tensors about the respective CoMs with the
    axes of Sigma_n (so ^C R_G = ^C R_L = E_3).  Returns the composite inertia in Sigma_n.
    """
    m_c = m_n + m_l
    p_c = (m_n * np.asarray(p_n) + m_l * np.asarray(p_l)) / m_c

    def shifted(m: float, inertia: np.ndarray, p: np.ndarray) -> np.ndarray:
        r = p - p_c
        return inertia + m * (r @ r * np.eye(3) - np.outer(r, r))

    i_c = shifted(m_n, np.asarray(i_n), np.asarray(p_n)) + shifted(m_l, np.asarray(i_l),
                                                                    np.asarray(p_l))
    check_inertia(i_c, 'composite body inertia')
    return pin.Inertia(m_c, p_c, i_c)


def paper_payload() -> Payload:
    """The case-study payload of Section 5.2."""
    c13 = np.array([0.0, 0.035, 0.0, 0.956])
    return Payload(3.0e4, np.array([1.08e6, 7.6e4, 1.08e6]), np.array([0.0, 1.725, 0.0]),
                   coefficients=(c13, np.array([0.0, 1.0]), c13))
