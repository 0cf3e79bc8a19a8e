"""The tracker's health items (no ROS): filter phase and visibility, input rates, rejections."""

from ir_beacon_tracker.core.health import tracker_health
from ir_beacon_tracker.core.tracker import Phase, TrackerParams
from precland_common.core.health import ERROR, OK, WARN, RateMeter
from precland_common.ros import interfaces as itf

TOPICS = {"image": itf.CAMERA_IMAGE, "odom": itf.QUAD_ODOM, "range": itf.QUAD_RANGE,
          "camera_info": itf.CAMERA_INFO}


def _rates(image_hz=50.0, odom_hz=400.0, range_hz=100.0, seconds=2.0):
    out = {}
    for name, hz in (("image", image_hz), ("odom", odom_hz), ("range", range_hz), ("camera_info", image_hz)):
        meter = RateMeter(TOPICS[name])
        for k in range(int(hz * seconds)):
            meter.tick(k / hz)
        out[name] = meter.read(seconds)
    return out


def _items(phase=Phase.TRACKING, camera=True, visible=True, rejected=None, recent=None, **rates):
    items = tracker_health(phase, camera, visible, 120, 0.04, 0.02, {"saturated": 2}, _rates(**rates),
                           TrackerParams(), rejected or {}, recent or {})
    return {item.name: item for item in items}


def test_tracking_with_inputs_at_their_rates_is_ok():
    items = _items()
    assert [items[n].level for n in ("filter", "inputs", "rejections")] == [OK, OK, OK]
    assert items["filter"].message == "tracking: beacon visible; 120 estimates published"
    assert items["filter"].values["frame_notes.saturated"] == 2
    assert items["filter"].values["phase"] == "tracking"
    # The minima come from the filter's own parameters: 10 detections in 0.5 s, gaps of at most 0.1 s.
    assert items["inputs"].message == ("image 50 Hz (at least 20 Hz), odom 400 Hz (at least 10 Hz), "
                                       "range 100 Hz")


def test_the_filter_item_says_the_phase_and_what_is_missing():
    assert _items(visible=False)["filter"].message.startswith("tracking: beacon not in the last frame, "
                                                              "predicting (reset after 1 s without one)")
    init = _items(phase=Phase.INITIALISING)["filter"]
    assert init.level == OK
    assert init.message.startswith("beacon seen: initialising (10 detections within 0.5 s")
    empty = _items(phase=Phase.EMPTY, visible=False)["filter"]
    assert empty.level == OK and empty.message == "no beacon in view: nothing to publish"
    blind = _items(phase=Phase.EMPTY, camera=False)["filter"]
    assert blind.level == WARN and blind.message.startswith(f"no valid CameraInfo on {itf.CAMERA_INFO} yet")


def test_slow_images_or_odometry_warn_with_the_consequence():
    slow = _items(image_hz=15.0)["inputs"]
    assert slow.level == WARN and slow.message.startswith(
        f"{itf.CAMERA_IMAGE} at 15 Hz, below the 20 Hz needed: the filter cannot collect init_detections "
        "(10)")
    gappy = _items(odom_hz=8.0)["inputs"]
    assert gappy.level == WARN and "cannot be interpolated: frames are refused" in gappy.message
    no_lidar = _items(range_hz=0.0)["inputs"]
    assert no_lidar.level == OK and "range none yet" in no_lidar.message  # optional: altitude fallback


def test_rejections_warn_and_a_filter_reset_is_an_internal_fault():
    warn = _items(rejected={"encoding": 3}, recent={"encoding": 3})["rejections"]
    assert warn.level == WARN and "encoding 3" in warn.message
    fault = _items(rejected={"filter_reset_nonfinite": 1}, recent={"filter_reset_nonfinite": 1})["rejections"]
    assert fault.level == ERROR
    quiet = _items(rejected={"range_no_return": 50}, recent={"range_no_return": 50})["rejections"]
    assert quiet.level == OK and quiet.values == {"range_no_return": 50}
