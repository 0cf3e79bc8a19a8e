"""Blob detection on synthetic images with known beacon pixels."""

import numpy as np
import pytest
from ir_beacon_tracker.core.detection import DetectorParams, detect_blobs
from ir_beacon_tracker.testing.synth import blank_image, draw_ellipse, to_mono8
from precland_common.core.camera import CameraModel
from precland_common.core.validation import ParameterError

CAM = CameraModel()
PARAMS = DetectorParams()


def _image(rng, spots=(), background_dn=8.0, noise_dn=2.0):
    img = blank_image(CAM, background_dn, noise_dn, rng)
    for uv, ru, rv, peak, angle in spots:
        draw_ellipse(img, uv, ru, rv, peak, angle)
    return to_mono8(img)


@pytest.mark.parametrize("uv", [(159.5, 99.5), (10.27, 13.81), (301.63, 187.12), (80.5, 150.0)])
@pytest.mark.parametrize("radius_px", [1.6, 3.0, 8.0])
def test_centroid_of_a_noisy_beacon_is_subpixel_accurate(uv, radius_px):
    rng = np.random.default_rng(1)
    result = detect_blobs(_image(rng, [(uv, radius_px, radius_px, 250.0, 0.0)]), PARAMS)
    assert result.refused is None
    assert len(result.blobs) == 1
    blob = result.blobs[0]
    # Anti-aliased disc: the intensity-weighted centroid is unbiased up to quantisation and
    # noise; a disc of ~10 px (radius 1.6) keeps ~0.1 px of quantisation error.
    assert np.hypot(*(blob.uv_px - np.array(uv))) < (0.15 if radius_px < 2.0 else 0.08)
    assert blob.area_px == pytest.approx(np.pi * radius_px ** 2, rel=0.5)
    assert 0.5 < blob.confidence <= 1.0


@pytest.mark.parametrize("block", [[[64, 100], [64, 93]], [[90, 120]], [[70], [110]], [[60, 90], [50, 70]]])
def test_far_beacons_two_pixels_wide_are_found(block):
    # A beacon at 12 m covers 2 x 2 pixels. (cv2.moments reads an N x 2 array as a point list:
    # a first version lost every blob two pixels wide.)
    img = np.full((200, 320), 8, np.uint8)
    block = np.array(block, np.uint8)
    img[91:91 + block.shape[0], 154:154 + block.shape[1]] = block
    result = detect_blobs(img, PARAMS)
    assert len(result.blobs) == 1
    w = block.astype(float) - (PARAMS.threshold_dn - 1)
    vs, us = np.mgrid[0:block.shape[0], 0:block.shape[1]]
    expected = [154 + (w * us).sum() / w.sum(), 91 + (w * vs).sum() / w.sum()]
    assert np.allclose(result.blobs[0].uv_px, expected, atol=1e-9)


def test_shape_and_area_gates_remove_distractors_and_keep_the_beacon():
    rng = np.random.default_rng(2)
    beacon = ((120.3, 70.6), 3.0, 3.0, 250.0, 0.0)
    streak = ((250.0, 40.0), 14.0, 2.0, 250.0, 0.4)  # sun glint: elongation 7
    big = ((60.0, 150.0), 29.0, 29.0, 250.0, 0.0)  # a lamp close by: area ~2640 px
    lamp = ((230.0, 150.0), 9.0, 9.0, 250.0, 0.0)  # round, in the area range
    img = _image(rng, [beacon, streak, big, lamp])
    img[10, 300] = 255  # hot pixel: area 1
    result = detect_blobs(img, PARAMS)
    uvs = [b.uv_px for b in result.blobs]
    assert any(np.hypot(*(uv - np.array(beacon[0]))) < 0.1 for uv in uvs)
    assert not any(np.hypot(*(uv - np.array(streak[0]))) < 5 for uv in uvs)
    assert not any(np.hypot(*(uv - np.array(big[0]))) < 5 for uv in uvs)
    assert not any(np.hypot(*(uv - np.array([300.0, 10.0]))) < 2 for uv in uvs)
    # The round lamp passes the shape gates: telling it from the beacon is the tracker's job.
    assert len(result.blobs) == 2


def test_several_beacon_like_blobs_are_all_reported_best_confidence_first():
    rng = np.random.default_rng(3)
    img = _image(rng, [((100.0, 50.0), 3.0, 3.0, 250.0, 0.0), ((200.0, 150.0), 3.0, 3.0, 90.0, 0.0)])
    result = detect_blobs(img, PARAMS)
    assert len(result.blobs) == 2
    assert result.blobs[0].confidence > result.blobs[1].confidence
    assert np.allclose(result.blobs[0].uv_px, [100.0, 50.0], atol=0.1)


def test_empty_image_has_no_detection():
    rng = np.random.default_rng(4)
    result = detect_blobs(_image(rng), PARAMS)
    assert result.blobs == () and result.refused is None


def test_saturated_image_is_refused():
    result = detect_blobs(np.full((200, 320), 255, np.uint8), PARAMS)
    assert result.blobs == () and result.refused == "saturated"


def test_sunlit_half_image_is_refused_even_with_a_beacon():
    rng = np.random.default_rng(5)
    img = _image(rng, [((100.0, 50.0), 3.0, 3.0, 250.0, 0.0)])
    img[:, 200:] = 230
    assert detect_blobs(img, PARAMS).refused == "saturated"


@pytest.mark.parametrize("seed", range(5))
def test_all_noise_images_give_no_detection(seed):
    rng = np.random.default_rng(seed)
    uniform = rng.integers(0, 256, (200, 320)).astype(np.uint8)
    assert detect_blobs(uniform, PARAMS).blobs == ()
    # Heavy Gaussian noise around the threshold: many small specks, none shaped like a beacon.
    noisy = to_mono8(blank_image(CAM, 8.0, 9.0, rng))
    result = detect_blobs(noisy, PARAMS)
    assert result.blobs == () or all(b.area_px < 4 for b in result.blobs)
    # Salt noise: isolated single pixels (area 1 < min_blob_area_px).
    salt = np.full((200, 320), 8, np.uint8)
    salt.flat[rng.choice(salt.size, 200, replace=False)] = 255
    assert detect_blobs(salt, PARAMS).blobs == () or detect_blobs(salt, PARAMS).refused is not None


def test_too_many_candidates_refuse_the_frame():
    rng = np.random.default_rng(6)
    spots = [((20.0 + 25.0 * i, 20.0 + 8.0 * i), 2.0, 2.0, 250.0, 0.0) for i in range(12)]
    spots += [((20.0 + 25.0 * i, 150.0), 2.0, 2.0, 250.0, 0.0) for i in range(8)]
    result = detect_blobs(_image(rng, spots), PARAMS)
    assert result.refused == "too_many_candidates" and result.blobs == ()


@pytest.mark.parametrize("field,value", [("threshold_dn", 0), ("min_blob_area_px", 0),
                                         ("max_elongation", 1.0), ("max_bright_fraction", 0.0),
                                         ("min_fill_ratio", 1.5)])
def test_invalid_detector_parameters_are_refused(field, value):
    with pytest.raises(ParameterError) as info:
        DetectorParams(**{field: value})
    assert info.value.name == field


def test_a_close_beacon_is_accepted_with_its_height_and_refused_without():
    # The beacon 0.2 m under the camera: a disc of radius ~70 px (~15,000 px, > max_blob_area_px).
    rng = np.random.default_rng(5)
    img = _image(rng, [((160.0, 100.0), 70.0, 70.0, 250.0, 0.0)])
    assert PARAMS.area_limit_px(None) == PARAMS.max_blob_area_px
    assert detect_blobs(img, PARAMS).blobs == ()
    close = detect_blobs(img, PARAMS, height_m=0.2)
    assert close.refused is None and len(close.blobs) == 1
    assert np.hypot(*(close.blobs[0].uv_px - [160.0, 100.0])) < 0.2
    # Far up, the same blob is too big for a beacon (a lamp on the ground, say).
    assert detect_blobs(img, PARAMS, height_m=3.0).blobs == ()
    assert PARAMS.area_limit_px(3.0) == PARAMS.max_blob_area_px
