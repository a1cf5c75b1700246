"""Type stubs of the beenav package (the extension module beenav._beenav).

Defaults shown as ``None`` are the library's own (``motion_model::AlignerSpec``
and the crates' config types); ``spec_defaults()`` returns them.
"""

import os
from typing import Any, Dict, Literal, Mapping, Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt

__version__: str

ArrayLike = npt.ArrayLike
Side = Union[int, Tuple[int, int]]
Plane = npt.NDArray[np.float32]

class AlignmentError(RuntimeError):
    """No usable estimate: an estimator failure (too few points, a singular
    system, textureless planes), or with ``strict=True`` an estimate whose
    status is unreliable. ``result`` holds that estimate (None for a failure)."""

    result: Optional["AlignResult"]

def iei(
    image: ArrayLike,
    *,
    block: Optional[Side] = None,
    stride: Optional[Side] = None,
    threshold: Optional[float] = None,
    entropy_model: Optional[Literal["proportional", "histogram"]] = None,
    histogram_bins: Optional[int] = None,
    threads: int = 1,
) -> Plane:
    """The intensity entropy image, values in [0, 1]; defaults block 9,
    stride 1, threshold 0.1, proportional model, 32 bins (histogram only).
    Output is (rows - block_h)//sy + 1 by (columns - block_w)//sx + 1;
    output pixel (0, 0) sits at source pixel ((block_w - 1)/2, (block_h - 1)/2)."""

def cei(
    image: ArrayLike,
    *,
    block: Optional[Side] = None,
    stride: Optional[Side] = None,
    contrast_block: Optional[Side] = None,
    contrast_stride: Optional[Side] = None,
    threshold: Optional[float] = None,
    contrast_floor: Optional[float] = None,
    entropy_model: Optional[Literal["proportional", "histogram"]] = None,
    histogram_bins: Optional[int] = None,
    threads: int = 1,
) -> Plane:
    """The contrast entropy image, values in [0, 1]; defaults contrast block
    5, entropy block 9, strides 1, threshold 0.1, contrast floor 0.15 (0 is
    the paper's CEI), proportional model, 32 bins (histogram only)."""

def transform(
    image: ArrayLike,
    kind: Optional[Literal["identity", "iei", "cei", "gradient"]] = None,
    *,
    threads: int = 1,
    **spec: Any,
) -> Plane:
    """The plane an aligner spec's ``transform`` computes (default
    "gradient"), spec keys as keyword arguments."""

def align(
    reference: ArrayLike,
    live: ArrayLike,
    *,
    preset: Literal["default", "paper"] = "default",
    prior: Union["AlignResult", Sequence[float], None] = None,
    threads: int = 1,
    strict: bool = False,
    ref_altitude: Optional[float] = None,
    gsd_at_ref: Optional[float] = None,
    transform: Optional[Literal["identity", "iei", "cei", "gradient"]] = ...,
    estimator: Optional[Literal["paper_lk", "pyramid_lk", "direct", "retransform", "ecc"]] = ...,
    motion_model: Optional[Literal["affine", "similarity"]] = ...,
    **spec: Any,
) -> "AlignResult":
    """The global affine motion from ``reference`` to ``live`` and the live
    camera's pose offset. Spec keys (see ``spec_defaults()``) as keyword
    arguments over ``preset``; ``ValueError`` names an unknown or bad one.
    ``strict=True`` raises ``AlignmentError`` for an unreliable estimate."""

def spec_defaults(preset: Literal["default", "paper"] = "default") -> Dict[str, Any]:
    """Every aligner spec key with the preset's value."""

def load_image(path: Union[str, "os.PathLike[str]"]) -> Plane:
    """A PNG/JPEG/TIFF/BMP/PNM or 2-D .npy file as the command line reads it."""

def navigate(
    scenario: Union["Scenario", Mapping[str, Any], str, None] = None,
    *,
    seed: Optional[int] = None,
    iterations: Optional[int] = None,
    map: Optional[ArrayLike] = None,
    threads: int = 1,
) -> Dict[str, Any]:
    """Fly a scenario; per-step records as numpy arrays (``step``,
    ``true_x_m``, ``error_x_m``, ``measured_x_m``, ``estimate_x_m``, ``nis``, ``nees``,
    ``status``, ...) and the run (``final_error_m``, ``run_status``, ...)."""

class AlignResult:
    """The result of ``align``: affine (centred source pixels), covariance,
    assessment, pose offset."""

    @property
    def a(self) -> npt.NDArray[np.float64]: ...
    @property
    def matrix(self) -> npt.NDArray[np.float64]: ...
    @property
    def covariance(self) -> npt.NDArray[np.float64]: ...
    @property
    def scale(self) -> float: ...
    @property
    def rotation_deg(self) -> float: ...
    @property
    def translation_px(self) -> Tuple[float, float]: ...
    @property
    def n_points(self) -> int: ...
    @property
    def n_inliers(self) -> int: ...
    @property
    def rms(self) -> float: ...
    @property
    def model(self) -> str: ...
    @property
    def status(self) -> Literal["ok", "unreliable"]: ...
    @property
    def ok(self) -> bool: ...
    @property
    def reason(self) -> Optional[str]: ...
    @property
    def confidence(self) -> float: ...
    @property
    def dx_m(self) -> Optional[float]: ...
    @property
    def dy_m(self) -> Optional[float]: ...
    @property
    def z_live_m(self) -> Optional[float]: ...
    @property
    def yaw_deg(self) -> Optional[float]: ...
    @property
    def pose_covariance(self) -> Optional[npt.NDArray[np.float64]]: ...
    @property
    def transform(self) -> str:
        """The plane's name as ``beenav align --json`` prints it ("grad-mag",
        "cei", "iei", "identity")."""
    @property
    def estimator(self) -> str: ...
    def to_dict(self) -> Dict[str, Any]:
        """The object ``beenav align --json`` prints."""

class Scenario:
    """A navigation scenario (every constant of a run)."""

    @staticmethod
    def paper() -> "Scenario": ...
    @staticmethod
    def real() -> "Scenario": ...
    @staticmethod
    def from_toml(text: str) -> "Scenario": ...
    @staticmethod
    def from_dict(value: Mapping[str, Any]) -> "Scenario": ...
    def to_toml(self) -> str: ...
    def to_dict(self) -> Dict[str, Any]: ...
    @property
    def name(self) -> str: ...
    @property
    def seed(self) -> int: ...
    @property
    def iterations(self) -> int: ...
