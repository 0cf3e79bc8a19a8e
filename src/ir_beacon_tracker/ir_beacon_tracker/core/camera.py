"""Pinhole camera model and camera mounting (no ROS).

Frames: the camera optical frame C has x right in the image, y down in the
image and z along the optical axis (REP-103 ``*_optical``). Pixel coordinates
follow ROS CameraInfo: the centre of pixel (i, j) is at (u, v) = (j, i), so
the principal point of a 320 x 200 image without offset is (159.5, 99.5).

Distortion: the CameraInfo ``D`` vector in OpenCV order (plumb_bob = k1, k2,
p1, p2, k3; rational_polynomial = 8 coefficients); an empty or all-zero ``D``
means none. Undistortion uses ``cv2.undistortPoints``, projection uses
``cv2.projectPoints``, so both directions share OpenCV's model.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import cv2
import numpy as np
from dob_controller.core.validation import ParameterError, require_finite, require_positive

SUPPORTED_DISTORTION_MODELS = ("", "none", "plumb_bob", "rational_polynomial")


@dataclass(frozen=True)
class CameraModel:
    """Intrinsics of one camera (what a CameraInfo message carries)."""

    width_px: int = 320
    height_px: int = 200
    fx_px: float = 160.0 / math.tan(math.radians(30.0))
    fy_px: float = 100.0 / math.tan(math.radians(17.5))
    cx_px: float = 159.5
    cy_px: float = 99.5
    distortion: tuple[float, ...] = ()

    def __post_init__(self):
        for name in ("width_px", "height_px"):
            value = getattr(self, name)
            if not isinstance(value, int) or isinstance(value, bool) or value <= 0:
                raise ParameterError(name, f"must be a positive integer, got {value!r}")
        for name in ("fx_px", "fy_px"):
            require_positive(name, getattr(self, name))
        for name in ("cx_px", "cy_px"):
            require_finite(name, getattr(self, name))
        if len(self.distortion) not in (0, 4, 5, 8, 12, 14):
            raise ParameterError("distortion", f"needs 0, 4, 5, 8, 12 or 14 coefficients, "
                                 f"got {len(self.distortion)}")
        for i, d in enumerate(self.distortion):
            require_finite(f"distortion[{i}]", d)

    @property
    def K(self) -> np.ndarray:
        return np.array([[self.fx_px, 0.0, self.cx_px], [0.0, self.fy_px, self.cy_px], [0.0, 0.0, 1.0]])

    @property
    def has_distortion(self) -> bool:
        return any(d != 0.0 for d in self.distortion)

    def pixels_to_normalised(self, uv_px: np.ndarray) -> np.ndarray:
        """(N, 2) pixels -> (N, 2) undistorted normalised coordinates (x/z, y/z)."""
        uv = np.asarray(uv_px, dtype=np.float64).reshape(-1, 2)
        if not self.has_distortion:
            return np.column_stack(((uv[:, 0] - self.cx_px) / self.fx_px,
                                    (uv[:, 1] - self.cy_px) / self.fy_px))
        out = cv2.undistortPoints(uv.reshape(-1, 1, 2), self.K, np.asarray(self.distortion, dtype=np.float64))
        return out.reshape(-1, 2)

    def project_C(self, p_C_m: np.ndarray) -> np.ndarray | None:
        """Pixel (u, v) of a point in the optical frame, None if behind the camera."""
        p = np.asarray(p_C_m, dtype=np.float64)
        if p[2] <= 1e-9:
            return None
        if not self.has_distortion:
            return np.array([self.fx_px * p[0] / p[2] + self.cx_px, self.fy_px * p[1] / p[2] + self.cy_px])
        uv, _ = cv2.projectPoints(p.reshape(1, 1, 3), np.zeros(3), np.zeros(3), self.K,
                                  np.asarray(self.distortion, dtype=np.float64))
        return uv.reshape(2)

    def contains(self, uv_px: np.ndarray) -> bool:
        u, v = uv_px
        return -0.5 <= u <= self.width_px - 0.5 and -0.5 <= v <= self.height_px - 0.5


def _default_R_BC() -> tuple[float, ...]:
    # Columns x_c = (0,-1,0), y_c = (-1,0,0), z_c = (0,0,-1) in FLU, row-major.
    return (0.0, -1.0, 0.0,
            -1.0, 0.0, 0.0,
            0.0, 0.0, -1.0)


@dataclass(frozen=True)
class CameraMount:
    """Where the camera sits on the body: p_B = R_BC p_C + p_BC_B_m."""

    R_BC_rowmajor: tuple[float, ...] = field(default_factory=_default_R_BC)
    p_BC_B_m: tuple[float, float, float] = (0.0, 0.0, -0.05)

    def __post_init__(self):
        if len(self.R_BC_rowmajor) != 9:
            raise ParameterError("R_BC_rowmajor", "needs 9 numbers (3x3, row-major)")
        for i, value in enumerate(self.R_BC_rowmajor):
            require_finite(f"R_BC_rowmajor[{i}]", value)
        R = np.asarray(self.R_BC_rowmajor, dtype=float).reshape(3, 3)
        if not np.allclose(R.T @ R, np.eye(3), atol=1e-6) or np.linalg.det(R) < 0.0:
            raise ParameterError("R_BC_rowmajor", "must be a rotation matrix (orthonormal, det +1)")
        if len(self.p_BC_B_m) != 3:
            raise ParameterError("p_BC_B_m", "needs 3 numbers")
        for i, value in enumerate(self.p_BC_B_m):
            require_finite(f"p_BC_B_m[{i}]", value)

    @property
    def R_BC(self) -> np.ndarray:
        return np.asarray(self.R_BC_rowmajor, dtype=float).reshape(3, 3)

    @property
    def p_BC_B(self) -> np.ndarray:
        return np.asarray(self.p_BC_B_m, dtype=float)
