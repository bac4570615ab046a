"""gigapose.bop: the results CSV and detections readers / writers, and the BOP'19 evaluation, against the CLI."""

import json

import numpy as np
import pytest

import gigapose
from gigapose import bop
from conftest import require_shared

# The parts of a bop-eval report that do not depend on where and when it was computed.
SCORE_KEYS = ("AR", "AR_VSD", "AR_MSSD", "AR_MSPD", "scores", "targets", "rows_total", "rows_evaluated",
              "rows_ignored", "rows_ignored_by_reason")


def random_rotation(rng):
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q *= np.sign(np.diag(r))
    if np.linalg.det(q) < 0:
        q[:, 0] = -q[:, 0]
    return q


def test_results_csv_round_trip_is_exact(tmp_path):
    rng = np.random.default_rng(5)
    rows = [bop.Result(2, im, obj, float(rng.uniform()), random_rotation(rng), rng.normal(size=3) * 300,
                       time=0.125 * im) for im in (3, 4) for obj in (1, 5, 8)]
    path = tmp_path / "results.csv"
    bop.write_results(path, rows)
    assert path.read_text() == bop.format_results(rows)
    back = bop.read_results(path)
    assert len(back) == len(rows)
    for a, b in zip(rows, back):
        assert (a.scene_id, a.im_id, a.obj_id, a.score, a.time) == (b.scene_id, b.im_id, b.obj_id, b.score, b.time)
        np.testing.assert_array_equal(a.R, b.R)
        np.testing.assert_array_equal(a.t, b.t)
        assert b.R.dtype == np.float64 and b.R.shape == (3, 3) and b.t.shape == (3,)


def test_results_csv_with_instance_ids(tmp_path):
    rng = np.random.default_rng(1)
    rows = [bop.Result(1, 1, 1, 0.5, random_rotation(rng), np.ones(3), time=1.0, instance_id=i) for i in range(3)]
    path = tmp_path / "multi.csv"
    bop.write_results(path, rows)
    assert [r.instance_id for r in bop.read_results(path)] == [0, 1, 2]


def test_malformed_results_csv_raises_naming_the_line(tmp_path):
    path = tmp_path / "bad.csv"
    path.write_text("scene_id,im_id,obj_id,score,R,t,time\n1,2,3,0.5,1 0 0 0 1 0 0 0,0 0 0,1\n")
    with pytest.raises(gigapose.Error, match="bad.csv"):
        bop.read_results(path)


def test_result_from_estimate_without_pose_raises():
    class NoPose:
        R = None
        failure_reason = "too few correspondences"

    with pytest.raises(ValueError, match="too few correspondences"):
        bop.Result.from_estimate(NoPose(), 1, 2, 3)


@pytest.mark.parametrize("compressed", [True, False])
def test_detections_round_trip(example, tmp_path, compressed):
    mask = example["mask"]
    detection = bop.Detection.from_mask(2, 3, 5, mask, score=0.75, time=0.5)
    ys, xs = np.nonzero(mask)
    assert detection.bbox == (xs.min(), ys.min(), xs.max() - xs.min() + 1, ys.max() - ys.min() + 1)
    path = tmp_path / "detections.json"
    bop.write_detections(path, [detection, bop.Detection(2, 3, 8, (1.0, 2.0, 3.0, 4.0), 0.5)], compressed=compressed)
    entries = json.loads(path.read_text())
    assert isinstance(entries[0]["segmentation"]["counts"], str if compressed else list)
    back = bop.read_detections(path)
    assert len(back) == 2
    assert (back[0].scene_id, back[0].image_id, back[0].category_id) == (2, 3, 5)
    assert back[0].bbox == detection.bbox and back[0].score == 0.75 and back[0].time == 0.5
    np.testing.assert_array_equal(back[0].mask, mask)
    assert back[1].mask is None and back[1].bbox == (1.0, 2.0, 3.0, 4.0)


def test_rle_round_trip(example):
    mask = example["mask"]
    rle = bop.encode_rle(mask)
    assert rle["size"] == list(mask.shape)
    assert int(rle["counts"][1::2].sum()) == int(mask.sum())
    np.testing.assert_array_equal(bop.decode_rle(rle), mask)


def cli_scores(cli, tmp_path, dataset, results, *extra):
    out = tmp_path / (results.stem + "_cli_scores.json")
    cli("bop-eval", "--dataset", dataset, "--results", results, "--out", out, *extra)
    return json.loads(out.read_text())


def subset(report):
    return {k: report[k] for k in SCORE_KEYS if k in report}


def test_python_written_submission_scores_as_the_cli(cli, tmp_path):
    lmo = require_shared("data/lmo-mini")
    original = lmo / "results" / "cnos-fastsammegapose_lmo-test.csv"
    targets = lmo / "test_targets_bop19_im3_all.json"
    rewritten = tmp_path / "rewritten.csv"
    bop.write_results(rewritten, bop.read_results(original))
    expected = cli_scores(cli, tmp_path, lmo, original, "--targets", targets)
    got = bop.evaluate(lmo, rewritten, targets=targets)
    assert subset(got) == subset(expected)
    assert got["average_time_per_image"] == expected["average_time_per_image"]
    assert {"AR_VSD", "AR_MSSD", "AR_MSPD"} <= set(got)
    only_mssd = bop.evaluate(lmo, rewritten, errors=("mssd",), targets=targets)
    assert "AR_MSSD" in only_mssd and "AR_VSD" not in only_mssd
    assert only_mssd["AR_MSSD"] == expected["AR_MSSD"]


def test_python_estimates_csv_scores_as_bop_infer(cli, model, tmp_path):
    lmo = require_shared("data/lmo-mini")
    scene = lmo / "test" / "000002"
    mask = gigapose.read_mask(scene / "mask_visib" / "000003_000001.png")  # gt_id 1 = obj 5, the single target
    detections_path = tmp_path / "detections.json"
    bop.write_detections(detections_path, [bop.Detection.from_mask(2, 3, 5, mask, score=0.9, time=0.25)])

    # The CLI: onboarding (level 0) + estimation + CSV.
    cli_csv = tmp_path / "cli.csv"
    cli("bop-infer", "--dataset", lmo, "--detections", detections_path, "--out", cli_csv, "--level", 0,
        "--no-progress")

    # Python, on the bank file bop-infer wrote: estimate each detection, write the CSV.
    bank = gigapose.Bank.load(tmp_path / "cli.csv.banks" / "obj_000005.bank")
    K = np.array(json.loads((scene / "scene_camera.json").read_text())["3"]["cam_K"], dtype=np.float64).reshape(3, 3)
    rgb = gigapose.read_image(scene / "rgb" / "000003.png")
    rows = []
    for detection in bop.read_detections(detections_path):
        estimate = model.estimate(rgb, K, bank, mask=detection.mask, bbox=detection.bbox)
        top = estimate.hypotheses[0]
        rows.append(bop.Result(detection.scene_id, detection.image_id, detection.category_id, top.score, top.R,
                               top.t, time=detection.time + estimate.timings["total"] / 1000.0))
    python_csv = tmp_path / "python.csv"
    bop.write_results(python_csv, rows)

    cli_rows, python_rows = bop.read_results(cli_csv), bop.read_results(python_csv)
    assert len(cli_rows) == len(python_rows) == 1
    for a, b in zip(cli_rows, python_rows):
        assert (a.scene_id, a.im_id, a.obj_id, a.score) == (b.scene_id, b.im_id, b.obj_id, b.score)
        np.testing.assert_array_equal(a.R, b.R)
        np.testing.assert_array_equal(a.t, b.t)
    from_python = bop.evaluate(lmo, python_csv)
    assert subset(from_python) == subset(cli_scores(cli, tmp_path, lmo, cli_csv))
    assert subset(from_python) == subset(cli_scores(cli, tmp_path, lmo, python_csv))
