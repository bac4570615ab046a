"""The Python API gives the CLI's results bit for bit on the shipped example (examples/lmo_obj5)."""

import json

import numpy as np

import gigapose
from conftest import EXAMPLE, strip_timings


def cli_estimate(cli, tmp_path, bank_path, *extra):
    out = tmp_path / "pose.json"
    cli("estimate", "--bank", bank_path, "--image", EXAMPLE / "rgb_000003.png", "--camera", EXAMPLE / "example.json",
        "--out", out, *extra, check=False)
    assert out.exists(), "gigapose estimate wrote no result"
    return json.loads(out.read_text())


def test_estimate_with_mask_equals_cli_bit_for_bit(cli, cli_bank, model, example, tmp_path):
    expected = cli_estimate(cli, tmp_path, cli_bank, "--mask", example["mask_path"])
    estimate = model.estimate(example["rgb"], example["K"], gigapose.Bank.load(cli_bank), mask=example["mask"])
    got = estimate.to_dict()
    assert strip_timings(got) == strip_timings(expected)  # every pose, score, id and count, compared exactly
    assert set(got["timings_ms"]) == set(expected["timings_ms"])
    assert expected["success"] and estimate.success
    np.testing.assert_array_equal(estimate.R, np.array(expected["pose"]["cam_R_m2c"]).reshape(3, 3))
    np.testing.assert_array_equal(estimate.t, np.array(expected["pose"]["cam_t_m2c"]))
    assert estimate.R.dtype == np.float64 and estimate.R.shape == (3, 3)
    assert estimate.t.dtype == np.float64 and estimate.t.shape == (3,)
    assert estimate.score == expected["score"]
    assert estimate.template_id == expected["hypotheses"][0]["template_id"]
    assert len(estimate.hypotheses) == len(expected["hypotheses"])
    for hypothesis, h in zip(estimate.hypotheses, expected["hypotheses"]):
        np.testing.assert_array_equal(hypothesis.R, np.array(h["cam_R_m2c"]).reshape(3, 3))
        np.testing.assert_array_equal(hypothesis.t, np.array(h["cam_t_m2c"]))
        assert hypothesis.score == h["score"] and hypothesis.template_id == h["template_id"]
    assert set(estimate.timings) == set(expected["timings_ms"])
    assert all(v >= 0 for v in estimate.timings.values())


def test_estimate_with_box_and_refinement_equals_cli_bit_for_bit(cli, cli_bank, model, example, tmp_path):
    ys, xs = np.nonzero(example["mask"])
    box = (int(xs.min()), int(ys.min()), int(xs.max() - xs.min() + 1), int(ys.max() - ys.min() + 1))
    expected = cli_estimate(cli, tmp_path, cli_bank, "--bbox", ",".join(map(str, box)), "--refine", 1,
                            "--hypotheses", 2)
    estimate = model.estimate(example["rgb"], example["K"], gigapose.Bank.load(cli_bank), bbox=box, refine=1,
                              hypotheses=2)
    got = estimate.to_dict()
    assert "refinement" in expected and "refinement" in got
    assert strip_timings(got) == strip_timings(expected)
    assert estimate.refined
    np.testing.assert_array_equal(estimate.R, np.array(expected["pose"]["cam_R_m2c"]).reshape(3, 3))
    np.testing.assert_array_equal(estimate.t, np.array(expected["pose"]["cam_t_m2c"]))
    best = expected["refinement"]["candidates"][expected["refinement"]["best"]]
    assert estimate.template_id == best["template_id"]
    assert "refinement" in estimate.timings


def test_onboard_writes_the_cli_bank(cli_bank, python_onboarding, tmp_path):
    bank = python_onboarding["bank"]
    path = tmp_path / "python.bank"
    bank.save(path)
    assert bank.num_templates == gigapose.Bank.load(cli_bank).num_templates
    assert path.read_bytes() == cli_bank.read_bytes()


def test_python_example_prints_the_pose_of_gigapose_demo(cli, model, example, python_onboarding, tmp_path):
    # The Python example of docs/PYTHON.md (at level 0): onboard in memory, estimate from the GT visible mask.
    cli("demo", "--level", 0, "--out", tmp_path / "demo")
    demo = json.loads((tmp_path / "demo" / "demo.json").read_text())["cases"][0]
    estimate = model.estimate(example["rgb"], example["K"], python_onboarding["bank"], mask=example["mask"])
    np.testing.assert_array_equal(estimate.R, np.array(demo["pose"]["cam_R_m2c"]).reshape(3, 3))
    np.testing.assert_array_equal(estimate.t, np.array(demo["pose"]["cam_t_m2c"]))
    assert estimate.score == demo["score"]
