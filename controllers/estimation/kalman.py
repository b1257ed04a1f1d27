"""Steady-state Kalman gains and exact discretisation of the estimators' linear models."""

from __future__ import annotations

import warnings

import numpy as np
import scipy.linalg

from friwalk_mj.controllers.walker import WalkerParams


def steady_state_gain(
    F: np.ndarray, H: np.ndarray, Q: np.ndarray, R: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Steady-state Kalman filter of x' = F x + w (cov Q), z = H x + v (cov R).

    Returns (K, P_prior, S): gain, prior (predicted) covariance and innovation covariance.
    The discrete algebraic Riccati equation is solved by SciPy, then the covariance recursion is
    iterated until it is a fixed point to 1e-12 relative (a guard for badly scaled systems: the
    angle variances here are ~1e-8 rad^2, the torque variances ~1e-3 N^2 m^2).
    """
    try:
        with warnings.catch_warnings():
            # A badly scaled system can make the QZ step warn; the iteration below then starts
            # from Q and settles the fixed point itself.
            warnings.simplefilter("error", scipy.linalg.LinAlgWarning)
            P = scipy.linalg.solve_discrete_are(F.T, H.T, Q, R)
    except (np.linalg.LinAlgError, ValueError, scipy.linalg.LinAlgWarning):
        P = Q.copy()
    P = 0.5 * (P + P.T)
    for _ in range(100000):
        S = H @ P @ H.T + R
        K = np.linalg.solve(S, H @ P).T
        P_post = P - K @ S @ K.T
        P_next = F @ P_post @ F.T + Q
        P_next = 0.5 * (P_next + P_next.T)
        converged = np.max(np.abs(P_next - P)) <= 1e-12 * np.max(np.abs(P_next))
        P = P_next
        if converged:
            break
    else:  # pragma: no cover - the systems here converge in a few thousand iterations
        raise RuntimeError("steady-state Kalman covariance did not converge")
    S = H @ P @ H.T + R
    K = np.linalg.solve(S, H @ P).T
    return K, P, S


def chain_model(dt: float, push_density: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Exact discretisation of an integrator chain per wheel, x = (alpha, alpha', psi) with
    each block over the n wheels of ``push_density`` (n x n): alpha' = speed, speed' = psi
    (+ a known acceleration, an input the prediction adds), psi' = white with covariance
    density ``push_density``.

    Returns (F, Q): x_(k+1) = F x_k (+ input) + w_k, cov(w) = Q.
    """
    W = push_density
    n = W.shape[0]
    I, Z = np.eye(n), np.zeros((n, n))
    F = np.block([[I, dt * I, 0.5 * dt * dt * I], [Z, I, dt * I], [Z, Z, I]])
    Q = np.block(
        [
            [dt**5 / 20.0 * W, dt**4 / 8.0 * W, dt**3 / 6.0 * W],
            [dt**4 / 8.0 * W, dt**3 / 3.0 * W, dt**2 / 2.0 * W],
            [dt**3 / 6.0 * W, dt**2 / 2.0 * W, dt * W],
        ]
    )
    return F, 0.5 * (Q + Q.T)


def coupled_model(
    walker: WalkerParams, dt: float, sigma_tau: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Exact discretisation of x = (alpha_l, alpha_r, alpha_l', alpha_r', tau_l, tau_r).

    Continuous: alpha' = speed; M speed' = tau^h + u - b_w speed; tau^h' = white (PSD sigma_tau^2 I).
    Returns (F, G, Q): x_{k+1} = F x_k + G u_k + w_k, u the brake torque held over the period.
    """
    M_inv = np.linalg.inv(walker.wheel_mass_matrix)
    Z, I2 = np.zeros((2, 2)), np.eye(2)
    A = np.block([[Z, I2, Z], [Z, -walker.b_w * M_inv, M_inv], [Z, Z, Z]])
    B = np.vstack([Z, M_inv, Z])
    aug = np.zeros((8, 8))
    aug[:6, :6], aug[:6, 6:] = A, B
    E = scipy.linalg.expm(aug * dt)
    F, G = E[:6, :6], E[:6, 6:]
    # van Loan: expm([[-A, L W L^T], [0, A^T]] dt) = [[., F^-1 Q], [0, F^T]].
    LWL = np.zeros((6, 6))
    LWL[4:, 4:] = sigma_tau**2 * I2
    vl = np.zeros((12, 12))
    vl[:6, :6], vl[:6, 6:], vl[6:, 6:] = -A, LWL, A.T
    C = scipy.linalg.expm(vl * dt)
    Q = C[6:, 6:].T @ C[:6, 6:]
    return F, G, 0.5 * (Q + Q.T)


def fused_update(
    F: np.ndarray, G: np.ndarray, Q: np.ndarray, H: np.ndarray, R: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The steady-state filter as one matrix: [x_post; innovation] = W [x_post_prev; u; z].

    Returns (W, K, P_prior, S) for x' = F x + G u + w (cov Q), z = H x + v (cov R).
    """
    K, P, S = steady_state_gain(F, H, Q, R)
    n, m, k = F.shape[0], H.shape[0], G.shape[1]
    IKH = np.eye(n) - K @ H
    W = np.zeros((n + m, n + k + m))
    W[:n, :n], W[:n, n : n + k], W[:n, n + k :] = IKH @ F, IKH @ G, K
    W[n:, :n], W[n:, n : n + k], W[n:, n + k :] = -H @ F, -H @ G, np.eye(m)
    return W, K, P, S
