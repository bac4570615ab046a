"""Bad inputs raise clear Python exceptions (with the library's messages); the GIL is released; progress works."""

import os
import signal
import threading
import time

import numpy as np
import pytest

import gigapose


@pytest.fixture(scope="module")
def bank(cli_bank):
    return gigapose.Bank.load(cli_bank)


def estimate(model, example, bank, **kwargs):
    args = {"rgb": example["rgb"], "K": example["K"], "bank": bank, "mask": example["mask"]}
    args.update(kwargs)
    return model.estimate(args.pop("rgb"), args.pop("K"), args.pop("bank"), **args)


def test_error_is_a_runtime_error():
    assert issubclass(gigapose.Error, RuntimeError)


@pytest.mark.parametrize("rgb, error, words", [
    (lambda rgb: rgb.astype(np.float32), TypeError, "dtype uint8"),
    (lambda rgb: rgb[:, :, 0].copy(), ValueError, "shape (H, W, 3)"),
    (lambda rgb: np.dstack([rgb, rgb[:, :, :1]]), ValueError, "shape (H, W, 3)"),
    (lambda rgb: rgb[:, ::-1], ValueError, "C-contiguous"),
    (lambda rgb: np.zeros((0, 0, 3), np.uint8), ValueError, "empty"),
    (lambda rgb: rgb.tolist(), TypeError, "numpy array"),
])
def test_bad_rgb_raises(model, example, bank, rgb, error, words):
    with pytest.raises(error, match="rgb") as info:
        estimate(model, example, bank, rgb=rgb(example["rgb"]))
    assert words in str(info.value)


@pytest.mark.parametrize("mask, error, words", [
    (lambda m: m.astype(np.float64), TypeError, "dtype bool or uint8"),
    (lambda m: m[:100], ValueError, "but rgb is 640x480"),
    (lambda m: m[:, :, None].copy(), ValueError, "shape (H, W)"),
    (lambda m: np.asfortranarray(m), ValueError, "C-contiguous"),
])
def test_bad_mask_raises(model, example, bank, mask, error, words):
    with pytest.raises(error, match="mask") as info:
        estimate(model, example, bank, mask=mask(example["mask"]))
    assert words in str(info.value)


def test_empty_mask_raises_the_library_error(model, example, bank):
    with pytest.raises(gigapose.Error, match="the detection mask is empty"):
        estimate(model, example, bank, mask=np.zeros_like(example["mask"]))


def test_uint8_mask_equals_bool_mask(model, example, bank):
    as_bool = estimate(model, example, bank)
    as_uint8 = estimate(model, example, bank, mask=example["mask"].astype(np.uint8) * 255)
    np.testing.assert_array_equal(as_bool.R, as_uint8.R)
    np.testing.assert_array_equal(as_bool.t, as_uint8.t)


def test_missing_detection_raises(model, example, bank):
    with pytest.raises(ValueError, match="give a detection"):
        estimate(model, example, bank, mask=None)


@pytest.mark.parametrize("bbox, error, words", [
    ((10, 10, 0, 5), ValueError, "positive width and height"),
    ((10, 10, 5), ValueError, "4 numbers"),
    (("a", "b", "c", "d"), TypeError, "real numbers"),
    ((10, 10, np.nan, 5), ValueError, "finite"),
])
def test_bad_bbox_raises(model, example, bank, bbox, error, words):
    with pytest.raises(error, match="bbox") as info:
        estimate(model, example, bank, mask=None, bbox=bbox)
    assert words in str(info.value)


def test_box_outside_the_image_raises_the_library_error(model, example, bank):
    with pytest.raises(gigapose.Error, match="lies outside the 640x480 image"):
        estimate(model, example, bank, mask=None, bbox=(700, 500, 20, 20))


@pytest.mark.parametrize("K, error, words", [
    (lambda K: K[:2], ValueError, "3x3"),
    (lambda K: K.astype(str), TypeError, "real numbers"),
    (lambda K: K + np.array([[0, 1, 0], [0, 0, 0], [0, 0, 0]]), ValueError, "no skew"),
    (lambda K: "572,573,325,242", TypeError, "real numbers"),
])
def test_bad_K_raises(model, example, bank, K, error, words):
    with pytest.raises(error, match="K") as info:
        estimate(model, example, bank, K=K(example["K"]))
    assert words in str(info.value)


def test_negative_focal_length_raises_the_library_error(model, example, bank):
    K = example["K"].copy()
    K[0, 0] = -K[0, 0]
    with pytest.raises(gigapose.Error, match="focal length fx must be positive"):
        estimate(model, example, bank, K=K)


def test_K_as_nested_list_equals_array(model, example, bank):
    a = estimate(model, example, bank)
    b = estimate(model, example, bank, K=example["K"].tolist())
    np.testing.assert_array_equal(a.R, b.R)


def test_wrong_bank_type_raises(model, example):
    with pytest.raises(TypeError, match="gigapose.Bank"):
        estimate(model, example, "obj.bank")


def test_missing_files_raise_the_library_errors(model, tmp_path):
    missing = tmp_path / "missing"
    with pytest.raises(gigapose.Error, match="missing.gpw"):
        gigapose.Model(weights=tmp_path / "missing.gpw")
    with pytest.raises(gigapose.Error, match="missing.bank"):
        gigapose.Bank.load(tmp_path / "missing.bank")
    with pytest.raises(gigapose.Error, match="missing.ply"):
        model.onboard(tmp_path / "missing.ply")
    with pytest.raises(gigapose.Error, match="does not exist"):
        gigapose.read_image(missing)
    with pytest.raises(gigapose.Error, match="does not exist"):
        gigapose.read_mask(missing)


def test_not_a_bank_raises(tmp_path):
    path = tmp_path / "bad.bank"
    path.write_bytes(b"not a bank at all")
    with pytest.raises(gigapose.Error, match="bad.bank"):
        gigapose.Bank.load(path)


def test_bad_units_and_level_raise(model, example):
    with pytest.raises(gigapose.Error, match="furlong"):
        model.onboard(example["mesh"], units="furlong")
    with pytest.raises(gigapose.Error, match="level"):
        model.onboard(example["mesh"], level=9)
    with pytest.raises(TypeError, match="progress"):
        model.onboard(example["mesh"], level=0, progress="yes")


def test_unknown_option_raises(tmp_path):
    with pytest.raises(gigapose.Error, match="no_such_option"):
        gigapose.Model(options={"similarity.no_such_option": 1})


def test_option_changes_the_estimate(example, bank):
    k1 = gigapose.Model(options={"similarity.k": 1})
    assert k1.options()["similarity"]["k"] == 1
    assert len(k1.estimate(example["rgb"], example["K"], bank, mask=example["mask"]).hypotheses) == 1


def test_refinement_without_mesh_raises(model, example, bank, tmp_path):
    with pytest.raises(gigapose.Error, match="nope.ply"):
        estimate(model, example, bank, refine=1, mesh=tmp_path / "nope.ply")
    with pytest.raises(ValueError, match="refine="):
        estimate(model, example, bank, refine_options={"iterations": 2})


def test_progress_callback_reports_every_step(python_onboarding):
    bank, calls = python_onboarding["bank"], python_onboarding["progress"]
    totals = {total for _, total in calls}
    assert totals == {3 * bank.num_templates}
    done = [d for d, _ in calls]
    assert done == sorted(done) and done[-1] == 3 * bank.num_templates


def test_progress_callback_exception_stops_onboarding(model, example):
    def stop(done, total):
        if done >= 5:
            raise KeyError("stop here")

    with pytest.raises(KeyError, match="stop here"):
        model.onboard(example["mesh"], level=0, progress=stop)


def test_gil_is_released_during_onboarding(model, example):
    result = {}

    def work():
        start = time.perf_counter()
        result["bank"] = model.onboard(example["mesh"], level=0)
        result["seconds"] = time.perf_counter() - start

    thread = threading.Thread(target=work)
    last = time.perf_counter()
    gaps = []
    thread.start()
    while thread.is_alive():
        time.sleep(0.002)
        now = time.perf_counter()
        gaps.append(now - last)
        last = now
    thread.join()
    assert result["bank"].num_templates > 0
    # Holding the GIL for the whole call would stall this loop for about the whole onboarding.
    assert max(gaps) < 0.5 * result["seconds"], (max(gaps), result["seconds"])


def test_ctrl_c_interrupts_onboarding(model, example):
    # SIGINT while the library works without a callback (level 2: 642 templates, far longer than the timer).
    # Python's own handler, as in an interactive session: a process started in the background by a
    # non-interactive shell inherits SIGINT ignored, and Python then installs no handler.
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    timer = threading.Timer(0.5, lambda: os.kill(os.getpid(), signal.SIGINT))
    timer.start()
    try:
        start = time.perf_counter()
        with pytest.raises(KeyboardInterrupt):
            model.onboard(example["mesh"], level=2)
        assert time.perf_counter() - start < 60
    finally:
        timer.cancel()
        signal.signal(signal.SIGINT, previous)
