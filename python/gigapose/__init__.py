"""gigapose: GigaPose novel-object 6D pose estimation from Python (the C++ / LibTorch library, docs/PYTHON.md).

    import gigapose
    model = gigapose.Model()                                    # models/gigapose-lite.gpw or $GIGAPOSE_WEIGHTS
    bank = model.onboard("obj_000005.ply")                      # once per object; bank.save("obj.bank")
    est = model.estimate(rgb, K, bank, mask=mask)               # rgb H x W x 3 uint8, K 3x3, mask H x W
    est.R, est.t, est.score, est.hypotheses, est.timings, est.to_dict()

Poses are cam_from_obj (BOP cam_R_m2c, cam_t_m2c in mm), OpenCV camera. Library errors raise gigapose.Error (a
RuntimeError) with the library's message; bad arrays raise TypeError / ValueError before any work.
"""

import os as _os
import warnings as _warnings


def _libgomp_loaded():
    try:
        with open("/proc/self/maps") as maps:
            return "libgomp" in maps.read()
    except OSError:
        return False


# libgomp (LibTorch's OpenMP) reads OMP_WAIT_POLICY once, when it is loaded, i.e. when the extension below is
# imported; with the default active spin-waiting every small op costs milliseconds on small VMs
# (../shared/docs/platform.md section 0; the gigapose binary re-executes itself for the same reason).
if "OMP_WAIT_POLICY" not in _os.environ:
    _late = _libgomp_loaded()
    _os.environ["OMP_WAIT_POLICY"] = "passive"
    if _late:
        _warnings.warn(
            "gigapose: libgomp was loaded before `import gigapose` (e.g. by torch) without OMP_WAIT_POLICY; "
            "set OMP_WAIT_POLICY=passive in the environment before starting Python for full speed",
            RuntimeWarning,
            stacklevel=2,
        )

import copy as _copy  # noqa: E402

import numpy as _np  # noqa: E402

from . import _gigapose  # noqa: E402
from ._gigapose import Bank, Error, read_camera, read_image, read_mask  # noqa: E402,F401

__version__ = _gigapose.__version__
_PACKAGE_DIR = _os.path.dirname(_os.path.abspath(__file__))
_DEFAULT_MODEL = _os.path.join("models", "gigapose-lite.gpw")

__all__ = ["Model", "Bank", "Estimate", "Hypothesis", "Error", "default_weights", "read_image", "read_mask",
           "read_camera", "bop"]


def default_weights():
    """The weight file Model() uses: $GIGAPOSE_WEIGHTS, else the shipped models/gigapose-lite.gpw (installed with
    the package, or of the repository the extension was built from). Raises gigapose.Error if there is none."""
    if "GIGAPOSE_WEIGHTS" in _os.environ:
        env = _os.environ["GIGAPOSE_WEIGHTS"]
        if not _os.path.isfile(env):
            raise Error(f"GIGAPOSE_WEIGHTS names '{env}', which does not exist")
        return env
    candidates = [_os.path.join(_PACKAGE_DIR, _DEFAULT_MODEL), _os.path.join(_gigapose.SOURCE_DIR, _DEFAULT_MODEL)]
    directory = _PACKAGE_DIR
    for _ in range(6):  # a package directory inside a checkout (<repo>/build/python/gigapose, <repo>/python/gigapose)
        directory = _os.path.dirname(directory)
        candidates.append(_os.path.join(directory, _DEFAULT_MODEL))
    for candidate in candidates:
        if _os.path.isfile(candidate):
            return _os.path.normpath(candidate)
    raise Error("no weight file given and no default model found ($GIGAPOSE_WEIGHTS, else models/gigapose-lite.gpw "
                "of the package or the repository): pass Model(weights=FILE)")


class Hypothesis:
    """One coarse pose hypothesis (top-K, best first): R (3x3 float64), t (mm, (3,) float64), score (RANSAC
    inliers / 256), template_id, retrieval_rank, retrieval_score, num_correspondences, num_inliers,
    query_rotation_deg."""

    __slots__ = ("R", "t", "score", "template_id", "retrieval_rank", "retrieval_score", "num_correspondences",
                 "num_inliers", "query_rotation_deg")

    def __init__(self, d):
        self.R = _pose_R(d)
        self.t = _pose_t(d)
        for name in self.__slots__[2:]:
            setattr(self, name, d[name])

    def __repr__(self):
        return (f"Hypothesis(score={self.score:.4f}, template_id={self.template_id}, "
                f"t={_np.array2string(self.t, precision=1)})")


def _pose_R(pose):
    return _np.array(pose["cam_R_m2c"], dtype=_np.float64).reshape(3, 3)


def _pose_t(pose):
    return _np.array(pose["cam_t_m2c"], dtype=_np.float64)


class Estimate:
    """The result of Model.estimate.

    success, failure_reason: as `gigapose estimate` reports them;
    R (3x3 float64), t (mm, (3,) float64), score, template_id: the pose (with refinement: the verified best, its
    verification score and its template), None when the estimate failed;
    hypotheses: the top-K coarse Hypothesis list, best first (filled even when success is False);
    timings: ms per stage (preprocess, f_ae, retrieval, f_ist_heads, ransac_recovery, total; + refinement);
    refined: whether refinement ran; query_rotations: the query crops used;
    to_dict(): the JSON of `gigapose estimate` (pipeline/report_json.h) as a dict, the same keys.
    """

    def __init__(self, result):
        self._dict = result
        self.success = result["success"]
        self.failure_reason = result.get("failure_reason", "")
        self.hypotheses = [Hypothesis(h) for h in result["hypotheses"]]
        self.query_rotations = result["query_rotations"]
        pose = result.get("pose")
        self.R = _pose_R(pose) if pose is not None else None
        self.t = _pose_t(pose) if pose is not None else None
        self.score = result.get("score")
        refinement = result.get("refinement")
        self.refined = refinement is not None
        self.template_id = None
        if refinement is not None and refinement["best"] >= 0:
            self.template_id = refinement["candidates"][refinement["best"]]["template_id"]
        elif pose is not None and self.hypotheses:
            self.template_id = self.hypotheses[0].template_id
        self.timings = dict(result["timings_ms"])
        if refinement is not None:
            self.timings["refinement"] = refinement["total_ms"]

    @property
    def T(self):
        """The pose as a 4x4 cam_from_obj matrix (t in mm), or None."""
        if self.R is None:
            return None
        T = _np.eye(4)
        T[:3, :3] = self.R
        T[:3, 3] = self.t
        return T

    def to_dict(self):
        """The result JSON of `gigapose estimate` (pose {cam_R_m2c, cam_t_m2c}, score, hypotheses, timings_ms, ...;
        with refinement: refinement, coarse_pose, coarse_score) as a new dict."""
        return _copy.deepcopy(self._dict)

    def __repr__(self):
        if self.R is None:
            return f"Estimate(success=False, failure_reason={self.failure_reason!r})"
        return (f"Estimate(success={self.success}, score={self.score:.4f}, template_id={self.template_id}, "
                f"t={_np.array2string(self.t, precision=1)} mm)")


class Model(_gigapose._Model):
    """The GigaPose networks of one weight file.

    Model(weights=None, bf16=False, threads=0, *, force_fp32=False, device="cpu", options=None)
      weights: a .gpw weight file; None = default_weights() (the shipped model or $GIGAPOSE_WEIGHTS);
      bf16: run the networks in bfloat16 (oneDNN); force_fp32: ignore a bf16 recommendation of the weight file;
      threads: torch intra-op threads, 0 = all cores (process-wide);
      options: estimator options by their `gigapose estimate` flag names, e.g. {"similarity.k": 5,
        "query_rotations": 1, "ransac.pixel_threshold": 14} (Model.options() lists them); they override the
        arguments above.
    """

    def __init__(self, weights=None, bf16=False, threads=0, *, force_fp32=False, device="cpu", options=None):
        weights = default_weights() if weights is None else _os.fspath(weights)
        super().__init__(weights, bf16=bool(bf16), force_fp32=bool(force_fp32), threads=int(threads), device=device,
                         options=options)

    def onboard(self, mesh_path, units="auto", *, level=None, progress=None):
        """Renders and encodes the templates of a mesh (what `gigapose onboard` does, in memory): returns a Bank.

        units: "auto" (= mm, warns if implausible), "mm", "cm" or "m"; level: template icosphere level (0: 42 views,
        1: 162, the reference and the default, 2: 642); progress: None (silent), True (progress bars on stderr) or
        a callable(done, total) called as templates are rendered and encoded (total = 3 x templates). Ctrl-C
        interrupts it (KeyboardInterrupt)."""
        return self._onboard(_os.fspath(mesh_path), units, level, progress)

    def estimate(self, rgb, K, bank, mask=None, bbox=None, refine=0, hypotheses=1, *, mesh=None,
                 refine_options=None):
        """Estimates the pose of the bank's object in one image (what `gigapose estimate` does).

        rgb: H x W x 3 uint8 RGB, C-contiguous; K: 3x3 intrinsics [[fx, 0, cx], [0, fy, cy], [0, 0, 1]];
        mask: H x W bool / uint8 (non-zero = object) and/or bbox: (x, y, w, h) px (COCO/BOP xywh);
        refine: render-and-match refinement iterations (not in the reference; 0 = off); hypotheses: top coarse
        hypotheses refined and verified; mesh: the mesh for refinement (default: the bank's mesh path, loaded with
        the bank's units); refine_options: other refinement options (e.g. {"subdivisions": 5}).
        Returns an Estimate; raises gigapose.Error on bad input (all-zero mask, box outside the image, ...)."""
        if not isinstance(bank, Bank):
            raise TypeError(f"bank must be a gigapose.Bank (Model.onboard or Bank.load), got {type(bank).__name__}")
        mesh = None if mesh is None else _os.fspath(mesh)
        return Estimate(self._estimate(rgb, K, bank, mask, bbox, int(refine), int(hypotheses), mesh, refine_options))

    def __repr__(self):
        return f"<gigapose.Model {self.weights!r}: {self.description}>"


from . import bop  # noqa: E402,F401
