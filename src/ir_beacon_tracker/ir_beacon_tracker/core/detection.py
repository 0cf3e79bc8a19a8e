"""IR beacon blob detection in a mono8 image (OpenCV, no ROS).

1. Whole-frame checks: a frame with more than ``max_bright_fraction`` of its
   pixels above the threshold (sun, saturation, all-noise) or with more than
   ``max_candidates`` bright components is refused as a whole: nothing in it
   can be told apart from the beacon.
2. Binary threshold, 8-connected components with stats (one pass over the
   bounding box of the bright pixels).
3. Per component: area gate, fill ratio (area / bounding box), elongation
   sqrt(lambda_max / lambda_min) of the second central moments of its pixels;
   the first moments of the intensity-weighted component (weights
   I - threshold + 1) give the sub-pixel centroid.
4. A confidence in [0, 1]: the product of a brightness score (mean weight over
   the component relative to 255 - threshold), a roundness score and a fill
   score, each 1 for an ideal disc and falling to 0 at the gate.

The area gate grows at close range: an emitter of fixed size covers an area
that scales with 1 / depth^2 (the simulator's beacon: ~3,400 px at 0.35 m,
~19,000 px at 0.15 m, area x depth^2 ~ 430 px m^2). Given the camera's height
above the beacon plane (the tracker passes the lidar range), the limit is
max(max_blob_area_px, max_blob_area_px_m2 / height^2), and the whole-frame
bright limit grows with it. Without a height the fixed far-field limit holds,
so a lamp close to the camera is still refused during the search.

Choosing among the surviving blobs needs the predicted position and lives in
:mod:`ir_beacon_tracker.core.tracker`.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from precland_common.core.validation import ParameterError, require_in_range, require_positive


@dataclass(frozen=True)
class DetectorParams:
    threshold_dn: int = 40  # mono8 level a beacon pixel must exceed (dark IR background ~10)
    min_blob_area_px: int = 2
    max_blob_area_px: int = 2500  # far field, and whenever the height is unknown
    max_blob_area_px_m2: float = 1000.0  # close range: area limit x height^2 (0 = fixed limit)
    min_fill_ratio: float = 0.35  # area / bounding-box area (disc: 0.785)
    max_elongation: float = 3.0  # sqrt of second-moment eigenvalue ratio (disc: 1)
    max_bright_fraction: float = 0.05  # of the frame above threshold -> frame refused
    max_candidates: int = 16  # components above threshold -> frame refused
    min_confidence: float = 0.05

    def __post_init__(self):
        require_in_range("threshold_dn", self.threshold_dn, 1, 254)
        require_positive("min_blob_area_px", self.min_blob_area_px)
        require_positive("max_blob_area_px", self.max_blob_area_px)
        if self.max_blob_area_px < self.min_blob_area_px:
            raise ParameterError("max_blob_area_px", "must be >= min_blob_area_px")
        require_in_range("min_fill_ratio", self.min_fill_ratio, 0.0, 1.0)
        require_in_range("max_elongation", self.max_elongation, 1.0, 100.0)
        if self.max_elongation <= 1.0:
            raise ParameterError("max_elongation", "must be > 1")
        require_in_range("max_bright_fraction", self.max_bright_fraction, 1e-6, 1.0)
        require_positive("max_candidates", self.max_candidates)
        require_in_range("min_confidence", self.min_confidence, 0.0, 1.0)
        require_in_range("max_blob_area_px_m2", self.max_blob_area_px_m2, 0.0, 1e9)

    def area_limit_px(self, height_m: float | None) -> float:
        """Largest accepted blob area with the camera height_m above the beacon plane (None: unknown)."""
        if height_m is None or not height_m > 0.0 or self.max_blob_area_px_m2 <= 0.0:
            return float(self.max_blob_area_px)
        return max(float(self.max_blob_area_px), self.max_blob_area_px_m2 / (height_m * height_m))


@dataclass(frozen=True)
class Blob:
    uv_px: np.ndarray  # sub-pixel centroid (u right, v down)
    area_px: int
    fill_ratio: float
    elongation: float
    peak_dn: int
    confidence: float


@dataclass(frozen=True)
class DetectionResult:
    blobs: tuple[Blob, ...]  # passed every gate, best confidence first
    refused: str | None  # 'saturated' or 'too_many_candidates' when the frame was refused
    n_components: int


def detect_blobs(image: np.ndarray, params: DetectorParams, height_m: float | None = None) -> DetectionResult:
    """Beacon candidates in a (H, W) uint8 image; height_m: camera above the beacon plane, if known."""
    _, binary = cv2.threshold(image, params.threshold_dn, 255, cv2.THRESH_BINARY)
    n_bright = cv2.countNonZero(binary)
    if n_bright == 0:
        return DetectionResult((), None, 0)
    max_area = params.area_limit_px(height_m)
    if n_bright > max(params.max_bright_fraction * image.size, 1.2 * max_area):
        return DetectionResult((), "saturated", 0)
    # Label only the bounding box of the bright pixels (usually a few hundred pixels).
    x0, y0, bw, bh = cv2.boundingRect(binary)
    image, binary = image[y0:y0 + bh, x0:x0 + bw], binary[y0:y0 + bh, x0:x0 + bw]
    n_labels, labels, stats, _ = cv2.connectedComponentsWithStats(binary, connectivity=8)
    n_components = n_labels - 1
    if n_components > params.max_candidates:
        return DetectionResult((), "too_many_candidates", n_components)
    span = 255.0 - params.threshold_dn
    blobs = []
    for label in range(1, n_labels):
        x, y, w, h, area = (int(s) for s in stats[label])
        if not params.min_blob_area_px <= area <= max_area:
            continue
        fill = area / float(w * h)
        if fill < params.min_fill_ratio:
            continue
        roi = image[y:y + h, x:x + w]
        mask = labels[y:y + h, x:x + w] == label
        # Moments in numpy: cv2.moments reads an N x 2 (or 1 x N) array as a point list, so a
        # blob two pixels wide would get the moments of a degenerate polygon (m00 = 0).
        vs, us = np.nonzero(mask)
        weights = roi[vs, us].astype(np.float64) - (params.threshold_dn - 1.0)
        m00 = float(weights.sum())
        if m00 <= 0.0:
            continue
        du, dv = us - us.mean(), vs - vs.mean()
        # Second central moments of the component's shape (unweighted: shape, not brightness);
        # the pixel-area term 1/12 keeps single pixels and lines finite.
        a = float(du @ du) / area + 1.0 / 12.0
        b = float(du @ dv) / area
        c = float(dv @ dv) / area + 1.0 / 12.0
        root = np.sqrt(0.25 * (a - c) ** 2 + b * b)
        lam_max, lam_min = 0.5 * (a + c) + root, 0.5 * (a + c) - root
        elongation = float(np.sqrt(lam_max / lam_min))
        if elongation > params.max_elongation:
            continue
        brightness = min(1.0, (m00 / area) / span)
        roundness = 1.0 - (elongation - 1.0) / (params.max_elongation - 1.0)
        fill_score = min(1.0, (fill - params.min_fill_ratio) / max(1e-6, 0.785 - params.min_fill_ratio))
        confidence = float(brightness * roundness * fill_score)
        if confidence < params.min_confidence:
            continue
        uv = np.array([x0 + x + float(weights @ us) / m00, y0 + y + float(weights @ vs) / m00])
        blobs.append(Blob(uv, area, fill, elongation, int(roi[vs, us].max()), confidence))
    blobs.sort(key=lambda blob: -blob.confidence)
    return DetectionResult(tuple(blobs), None, n_components)
