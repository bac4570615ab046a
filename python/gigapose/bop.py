"""BOP files and the BOP'19 evaluation (the library's readers, writers and evaluator; docs/PYTHON.md).

    dets = gigapose.bop.read_detections("cnos_lmo.json")        # CNOS detections: Detection list (d.mask decodes RLE)
    rows = [gigapose.bop.Result.from_estimate(est, scene_id=2, im_id=3, obj_id=5, time=0.5)]
    gigapose.bop.write_results("gigapose_lmo-test.csv", rows)   # BOP results CSV
    scores = gigapose.bop.evaluate("lmo", "gigapose_lmo-test.csv")  # = `gigapose bop-eval`: AR, AR_VSD, ...
"""

import os
import warnings
from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from ._gigapose import _bop

__all__ = ["Detection", "Result", "read_detections", "write_detections", "read_results", "write_results",
           "format_results", "evaluate", "encode_rle", "decode_rle"]


def encode_rle(mask):
    """An H x W bool / uint8 mask (non-zero = foreground) as COCO RLE {"size": [h, w], "counts": uint32 array}
    (uncompressed runs, column-major, zeros first, as pycocotools)."""
    height, width, counts = _bop.encode_rle(mask)
    return {"size": [height, width], "counts": counts}


def decode_rle(segmentation):
    """COCO RLE {"size": [h, w], "counts": runs or the compressed string} -> H x W bool mask."""
    height, width = segmentation["size"]
    return _bop.decode_rle(int(height), int(width), segmentation["counts"])


@dataclass
class Detection:
    """One CNOS / BOP default detection: bbox (x, y, w, h) px, score, time (s, -1 if absent), segmentation (COCO
    RLE dict or None); `mask` decodes it (H x W bool)."""

    scene_id: int
    image_id: int
    category_id: int  # = BOP obj_id
    bbox: tuple
    score: float = 1.0
    time: float = -1.0
    segmentation: Optional[dict] = None
    index: int = 0  # entry index in the file it was read from

    @property
    def mask(self):
        return None if self.segmentation is None else decode_rle(self.segmentation)

    @classmethod
    def from_mask(cls, scene_id, image_id, category_id, mask, score=1.0, time=-1.0, bbox=None):
        """A detection of `mask` (H x W bool / uint8); bbox defaults to the mask's tight box (x, y, w, h)."""
        mask = np.asarray(mask)
        if bbox is None:
            ys, xs = np.nonzero(mask)
            if len(xs) == 0:
                raise ValueError("from_mask: the mask is empty; give a bbox")
            bbox = (float(xs.min()), float(ys.min()), float(xs.max() - xs.min() + 1), float(ys.max() - ys.min() + 1))
        return cls(int(scene_id), int(image_id), int(category_id), tuple(float(v) for v in bbox), float(score),
                   float(time), encode_rle(np.ascontiguousarray(mask)))

    def _to_dict(self):
        return {"scene_id": self.scene_id, "image_id": self.image_id, "category_id": self.category_id,
                "bbox": tuple(self.bbox), "score": self.score, "time": self.time, "segmentation": self.segmentation}


@dataclass
class Result:
    """One row of a BOP results CSV: R (3x3, row-major in the file), t (mm), score, time (s per image, -1 unknown),
    instance_id (the multi-hypothesis variant's 8th column, -1 = none)."""

    scene_id: int
    im_id: int
    obj_id: int
    score: float
    R: np.ndarray
    t: np.ndarray
    time: float = -1.0
    instance_id: int = -1
    line: int = field(default=0, compare=False)  # 1-based line it was read from (0 = not read)

    @classmethod
    def from_estimate(cls, estimate, scene_id, im_id, obj_id, time=-1.0, instance_id=-1):
        """The row of an Estimate's pose and score (raises ValueError if the estimate has no pose)."""
        if estimate.R is None:
            raise ValueError(f"the estimate has no pose: {estimate.failure_reason}")
        return cls(int(scene_id), int(im_id), int(obj_id), float(estimate.score), estimate.R.copy(),
                   estimate.t.copy(), float(time), int(instance_id))

    def _to_dict(self):
        return {"scene_id": self.scene_id, "im_id": self.im_id, "obj_id": self.obj_id, "score": self.score,
                "R": self.R, "t": self.t, "time": self.time, "instance_id": self.instance_id}


def _row(result):
    return result if isinstance(result, dict) else result._to_dict()


def read_detections(path):
    """Reads a CNOS-format detections JSON (list of {scene_id, image_id, category_id, bbox, score, time,
    segmentation}); entries with an empty mask are kept and reported with a warning, as the library does."""
    detections, messages, _ = _bop.read_detections(os.fspath(path))
    for message in messages:
        warnings.warn(message, stacklevel=2)
    return [Detection(d["scene_id"], d["image_id"], d["category_id"], tuple(d["bbox"]), d["score"], d["time"],
                      None if d["segmentation"] is None else
                      {"size": list(d["segmentation"]["size"]), "counts": d["segmentation"]["counts"]}, d["index"])
            for d in detections]


def write_detections(path, detections, compressed=True):
    """Writes Detection objects (or dicts with their fields) as a CNOS-format JSON (compressed RLE strings by
    default, as pycocotools)."""
    _bop.write_detections(os.fspath(path), [_row(d) for d in detections], bool(compressed))


def read_results(path, check_times=True):
    """Reads a BOP results CSV (header optional; the 8-column instance_id variant too) as a list of Result; raises
    gigapose.Error naming the line on a malformed row, a non-orthonormal R or inconsistent times within an image."""
    rows, _, _ = _bop.read_results(os.fspath(path), bool(check_times))
    return [Result(r["scene_id"], r["im_id"], r["obj_id"], r["score"], r["R"], r["t"], r["time"], r["instance_id"],
                   r["line"]) for r in rows]


def format_results(results, header=True, with_instance_id=None):
    """The CSV text write_results writes (numbers in their shortest round-trip form)."""
    rows = [_row(r) for r in results]
    if with_instance_id is None:
        with_instance_id = any(r.get("instance_id", -1) >= 0 for r in rows)
    return _bop.format_results(rows, bool(header), bool(with_instance_id))


def write_results(path, results, header=True, with_instance_id=None):
    """Writes Result objects (or dicts with scene_id, im_id, obj_id, score, R, t, time) as a BOP results CSV
    (scene_id,im_id,obj_id,score,R,t,time; with_instance_id: the 8-column variant, default: when a row has one)."""
    rows = [_row(r) for r in results]
    if with_instance_id is None:
        with_instance_id = any(r.get("instance_id", -1) >= 0 for r in rows)
    _bop.write_results(os.fspath(path), rows, bool(header), bool(with_instance_id))


def evaluate(dataset, results_csv, errors=("vsd", "mssd", "mspd"), split="test", targets=None, vsd_delta=15.0,
             image_width=0):
    """The BOP'19 evaluation of a results CSV, what `gigapose bop-eval` computes (its --out report, as a dict):
    AR, AR_VSD / AR_MSSD / AR_MSPD (of the computed errors), scores.<error> {AR, recalls, ...},
    average_time_per_image, rows_*, targets, seconds.

    dataset: BOP dataset folder (camera.json, models_eval/, <split>/); errors: names or "vsd,mssd"; targets: the
    targets JSON (default <dataset>/test_targets_bop19.json); vsd_delta: mm (5 for ITODD); image_width: px for the
    MSPD factor 640 / width (0 = camera.json's)."""
    if isinstance(errors, str):
        errors = [e.strip() for e in errors.split(",")]
    return _bop.evaluate(os.fspath(dataset), os.fspath(results_csv), [str(e) for e in errors], split,
                         "" if targets is None else os.fspath(targets), float(vsd_delta), int(image_width))
