"""The source study's worked Kalman examples (its appendix B), rebuilt.

1. A linear KF on a third-order RLC circuit (states i_L, u_1, u_2; output u_2),
   discretised exactly (A = e^{A_c T}, B = int_0^T e^{A_c s} ds B_c), Q = 1e-4 I, R = 0.1.
2. An EKF on a nonlinear wheel-and-damper system (states z, z', phi, phi'; output phi'),
   Euler-discretised, Q = 1e-6 I, R = 1e-2, sinusoidal torque input.

The study's component values are not preserved, so the circuit and the mechanism are
reconstructions with the same states, outputs and noise levels:

* RLC: source u_in -> R1 -> node 1 (C1 to ground, voltage u_1) -> L (current i_L) ->
  node 2 (C2 and R2 to ground, voltage u_2):
  C1 u_1' = (u_in - u_1)/R1 - i_L,  L i_L' = u_1 - u_2,  C2 u_2' = i_L - u_2/R2.
* Wheel and damper: a wheel carrying an eccentric mass m_e at radius e, driven by a
  torque tau, rides on a spring-damper suspension (mass M, stiffness k, damping c):
  z'' = (-k z - c z' + m_e e phi'^2 cos phi) / M,
  phi'' = (tau - b phi' - m_e g e sin phi) / J.

Both filters are filterpy's (``KalmanFilter`` and ``ExtendedKalmanFilter``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from filterpy.kalman import ExtendedKalmanFilter, KalmanFilter
from scipy.linalg import expm

__all__ = ["RLCParams", "rlc_continuous", "discretize", "run_rlc", "WheelParams", "wheel_step",
           "wheel_jacobian", "run_wheel", "ExampleRun"]


@dataclass(frozen=True)
class ExampleRun:
    """One simulated run: time (T,), input (T,), truth (T, n), measurement (T,),
    estimate (T, n), covariance (T, n, n) and the observed state's index."""

    t: np.ndarray
    u: np.ndarray
    x: np.ndarray
    z: np.ndarray
    xhat: np.ndarray
    P: np.ndarray
    output_index: int

    def rmse(self) -> tuple[float, float]:
        """(measurement RMSE, filtered-output RMSE) against the true output."""
        y = self.x[:, self.output_index]
        return (float(np.sqrt(np.mean((self.z - y) ** 2))),
                float(np.sqrt(np.mean((self.xhat[:, self.output_index] - y) ** 2))))

    def nees(self) -> np.ndarray:
        """(T,) e' P^-1 e of the full state."""
        e = self.x - self.xhat
        return np.einsum("ti,ti->t", e, np.linalg.solve(self.P, e[..., None])[..., 0])


# ---------------------------------------------------------------------- RLC
@dataclass(frozen=True)
class RLCParams:
    R1: float = 1.0  # ohm
    R2: float = 2.0  # ohm
    C1: float = 0.5  # F
    C2: float = 0.5  # F
    L: float = 1.0  # H
    T: float = 0.1  # s, sample time
    q: float = 1e-4
    r: float = 0.1


def rlc_continuous(p: RLCParams) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(A_c (3, 3), B_c (3, 1), C (1, 3)) for the state (i_L, u_1, u_2)."""
    Ac = np.array([[0.0, 1.0 / p.L, -1.0 / p.L],
                   [-1.0 / p.C1, -1.0 / (p.R1 * p.C1), 0.0],
                   [1.0 / p.C2, 0.0, -1.0 / (p.R2 * p.C2)]])
    Bc = np.array([[0.0], [1.0 / (p.R1 * p.C1)], [0.0]])
    C = np.array([[0.0, 0.0, 1.0]])
    return Ac, Bc, C


def discretize(Ac: np.ndarray, Bc: np.ndarray, T: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretisation via one matrix exponential of [[A, B], [0, 0]]."""
    n, m = Bc.shape
    M = np.zeros((n + m, n + m))
    M[:n, :n], M[:n, n:] = Ac, Bc
    E = expm(M * T)
    return E[:n, :n], E[:n, n:]


def run_rlc(seed: int = 0, steps: int = 400, p: RLCParams | None = None) -> ExampleRun:
    """Simulate the circuit under a square-wave input and filter u_2 with a filterpy KF."""
    p = p or RLCParams()
    rng = np.random.default_rng(seed)
    Ac, Bc, C = rlc_continuous(p)
    A, B = discretize(Ac, Bc, p.T)
    t = np.arange(steps) * p.T
    u = np.where(np.sin(2 * np.pi * t / 8.0) >= 0, 1.0, -1.0)
    Q, R = p.q * np.eye(3), np.array([[p.r]])
    kf = KalmanFilter(dim_x=3, dim_z=1, dim_u=1)
    kf.F, kf.B, kf.H, kf.Q, kf.R = A, B, C, Q, R
    kf.x = np.zeros((3, 1))
    kf.P = np.eye(3) * 0.01
    x = rng.multivariate_normal(np.zeros(3), kf.P)
    xs, zs, xh, Ps = [], [], [], []
    for k in range(steps):
        z = float((C @ x)[0]) + rng.normal(0.0, math.sqrt(p.r))
        kf.update(np.array([[z]]))
        xs.append(x.copy())
        zs.append(z)
        xh.append(kf.x[:, 0].copy())
        Ps.append(kf.P.copy())
        kf.predict(u=np.array([[u[k]]]))
        x = A @ x + B[:, 0] * u[k] + rng.multivariate_normal(np.zeros(3), Q)
    return ExampleRun(t, u, np.array(xs), np.array(zs), np.array(xh), np.array(Ps), 2)


# ---------------------------------------------------------------------- wheel and damper
@dataclass(frozen=True)
class WheelParams:
    M: float = 1.0  # kg, suspended mass
    k: float = 20.0  # N/m
    c: float = 1.0  # N s/m
    me: float = 0.1  # kg, eccentric mass
    e: float = 0.1  # m, its radius
    J: float = 0.01  # kg m^2
    b: float = 0.01  # N m s
    g: float = 9.81
    torque: float = 0.2  # N m amplitude
    freq: float = 0.5  # Hz
    dt: float = 0.01  # s, Euler step
    q: float = 1e-6
    r: float = 1e-2


def wheel_step(x: np.ndarray, tau: float, p: WheelParams) -> np.ndarray:
    """One Euler step of (z, z', phi, phi')."""
    z, zd, ph, phd = x
    zdd = (-p.k * z - p.c * zd + p.me * p.e * phd ** 2 * math.cos(ph)) / p.M
    phdd = (tau - p.b * phd - p.me * p.g * p.e * math.sin(ph)) / p.J
    return np.array([z + p.dt * zd, zd + p.dt * zdd, ph + p.dt * phd, phd + p.dt * phdd])


def wheel_jacobian(x: np.ndarray, p: WheelParams) -> np.ndarray:
    """d wheel_step / d x (4, 4)."""
    _, _, ph, phd = x
    F = np.eye(4)
    F[0, 1] = p.dt
    F[1, 0] = -p.dt * p.k / p.M
    F[1, 1] = 1.0 - p.dt * p.c / p.M
    F[1, 2] = -p.dt * p.me * p.e * phd ** 2 * math.sin(ph) / p.M
    F[1, 3] = p.dt * 2 * p.me * p.e * phd * math.cos(ph) / p.M
    F[2, 3] = p.dt
    F[3, 2] = -p.dt * p.me * p.g * p.e * math.cos(ph) / p.J
    F[3, 3] = 1.0 - p.dt * p.b / p.J
    return F


class _WheelEKF(ExtendedKalmanFilter):
    def __init__(self, p: WheelParams) -> None:
        super().__init__(dim_x=4, dim_z=1)
        self.p = p
        self.tau = 0.0

    def predict_x(self, u=0) -> None:
        self.x = wheel_step(self.x[:, 0], self.tau, self.p).reshape(4, 1)


def run_wheel(seed: int = 0, steps: int = 1000, p: WheelParams | None = None) -> ExampleRun:
    """Simulate under a sinusoidal torque and filter phi' with a filterpy EKF."""
    p = p or WheelParams()
    rng = np.random.default_rng(seed)
    t = np.arange(steps) * p.dt
    u = p.torque * np.sin(2 * np.pi * p.freq * t)
    Q, R = p.q * np.eye(4), np.array([[p.r]])
    ekf = _WheelEKF(p)
    ekf.Q, ekf.R = Q, R
    ekf.x = np.zeros((4, 1))
    ekf.P = np.eye(4) * 1e-3
    x = rng.multivariate_normal(np.zeros(4), ekf.P)
    H = np.array([[0.0, 0.0, 0.0, 1.0]])
    xs, zs, xh, Ps = [], [], [], []
    for k in range(steps):
        z = x[3] + rng.normal(0.0, math.sqrt(p.r))
        ekf.update(np.array([[z]]), lambda s: H, lambda s: H @ s)
        xs.append(x.copy())
        zs.append(z)
        xh.append(ekf.x[:, 0].copy())
        Ps.append(ekf.P.copy())
        ekf.tau = u[k]
        ekf.F = wheel_jacobian(ekf.x[:, 0], p)
        ekf.predict()
        x = wheel_step(x, u[k], p) + rng.multivariate_normal(np.zeros(4), Q)
    return ExampleRun(t, u, np.array(xs), np.array(zs), np.array(xh), np.array(Ps), 3)
