"""The controller's model of the vehicle: the terms f and B of eq. (3)-(4) (no ROS).

The vehicle's parameters and eq. (1) mixing are shared with the simulator and
the bridge (precland_common.core.vehicle). The simulator's plant integrates the
full rigid-body dynamics with its own (true) parameter values, so the
controller meets a model mismatch.
"""

from __future__ import annotations

import math

import numpy as np
from precland_common.core.vehicle import GRAVITY_MPS2, VehicleParams


def model_f(xi_dot: np.ndarray, params: VehicleParams) -> np.ndarray:
    """f of eq. (4): [-g, gyroscopic terms] from Euler rates [z_dot, phi_dot, theta_dot, psi_dot].

    The paper prints (J_z - J_x)/J_x for the pitch term; Euler's equations give
    (J_z - J_x)/J_y, which is what eq. (4) states and what we use.
    """
    _, dphi, dtheta, dpsi = xi_dot
    jx, jy, jz = params.inertia_x_kgm2, params.inertia_y_kgm2, params.inertia_z_kgm2
    return np.array([
        -GRAVITY_MPS2,
        (jy - jz) / jx * dtheta * dpsi,
        (jz - jx) / jy * dpsi * dphi,
        (jx - jy) / jz * dphi * dtheta,
    ])


def rigid_body_attitude_model(xi: np.ndarray, xi_dot: np.ndarray,
                              params: VehicleParams) -> tuple[np.ndarray, np.ndarray]:
    """Exact Euler-angle dynamics of a rigid body: eta_ddot = f_att + B_att tau.

    With body rates w = W^-1 eta_dot (W: body rates -> Z-Y-X Euler rates) and
    Euler's equations J w_dot = tau - w x J w:
        eta_ddot = W J^-1 (tau - w x J w) + W_dot w
    Returns (f_att, B_att) with B_att = W J^-1 (3x3). Near hover W = I and this
    reduces to eq. (3); at the 15-20 deg of eq. (29) the off-diagonal terms
    reach 0.36, which eq. (3) leaves to the disturbance observer.
    (Scalar arithmetic: this runs at 400 Hz in every node and campaign step.)
    """
    phi, theta = float(xi[1]), float(xi[2])
    dphi, dtheta, dpsi = float(xi_dot[1]), float(xi_dot[2]), float(xi_dot[3])
    cf, sf = math.cos(phi), math.sin(phi)
    ct, st = math.cos(theta), math.sin(theta)
    tt = st / ct
    # w = W^-1 eta_dot
    p = dphi - st * dpsi
    q = cf * dtheta + sf * ct * dpsi
    r = -sf * dtheta + cf * ct * dpsi
    # W_dot w = d(W w)/dphi * phi_dot + d(W w)/dtheta * theta_dot at fixed w.
    a = (sf * q + cf * r) / (ct * ct)
    wdw = (
        (cf * tt * q - sf * tt * r) * dphi + a * dtheta,
        (-sf * q - cf * r) * dphi,
        (cf * q - sf * r) / ct * dphi + a * st * dtheta,
    )
    jx, jy, jz = params.inertia_x_kgm2, params.inertia_y_kgm2, params.inertia_z_kgm2
    # -(w x J w) / J, per axis
    ax = -(q * jz * r - r * jy * q) / jx
    ay = -(r * jx * p - p * jz * r) / jy
    az = -(p * jy * q - q * jx * p) / jz
    f_att = np.array([
        ax + sf * tt * ay + cf * tt * az + wdw[0],
        cf * ay - sf * az + wdw[1],
        (sf * ay + cf * az) / ct + wdw[2],
    ])
    b_att = np.array([
        [1.0 / jx, sf * tt / jy, cf * tt / jz],
        [0.0, cf / jy, -sf / jz],
        [0.0, sf / (ct * jy), cf / (ct * jz)],
    ])
    return f_att, b_att


def model_b(xi: np.ndarray, params: VehicleParams) -> np.ndarray:
    """Diagonal of B in eq. (4): [cos(phi) cos(theta) / m, 1/Jx, 1/Jy, 1/Jz]."""
    _, phi, theta, _ = xi
    return np.array([
        np.cos(phi) * np.cos(theta) / params.mass_kg,
        1.0 / params.inertia_x_kgm2,
        1.0 / params.inertia_y_kgm2,
        1.0 / params.inertia_z_kgm2,
    ])

