"""beenav: bee-inspired visual navigation, after Huang, Liu & Liu, *New Bionic
Navigation Algorithm Based on the Visual Navigation Mechanism of Bees* (Proc.
SPIE 9522, 952218, 2015).

The Rust crates of the beenav workspace with numpy in and out:

- ``iei(image, ...)``, ``cei(image, ...)``: the intensity and contrast entropy
  images; ``transform(image, kind, **spec)``: any plane an aligner compares.
- ``align(reference, live, ...)``: the global affine motion and the live
  camera's pose offset, an ``AlignResult``.
- ``navigate(scenario, seed=...)``: a navigation run, its per-step records as a
  dict of numpy arrays; ``Scenario.paper()``, ``Scenario.real()``.
- ``spec_defaults()``: every aligner parameter with the library's default.
- ``load_image(path)``: a file decoded as the ``beenav`` command line does.
- ``AlignmentError``: no usable estimate (or, with ``strict=True``, an
  unreliable one).

Images are 2-D arrays (rows x columns). float32 is used as it is, float64 is
narrowed to float32, uint8 and uint16 are mapped to [0, 1] (v/255, v/65535);
non-contiguous arrays are read element by element. Results are float32
(planes) or float64 (motions, poses). The GIL is released during the
computation; ``threads=`` is 1 (sequential, the default), 0 (all cores) or n,
with the same numbers for every value.
"""

from ._beenav import (
    AlignmentError,
    AlignResult,
    Scenario,
    align,
    cei,
    iei,
    load_image,
    navigate,
    spec_defaults,
    transform,
)

__all__ = [
    "AlignResult",
    "AlignmentError",
    "Scenario",
    "align",
    "cei",
    "iei",
    "load_image",
    "navigate",
    "spec_defaults",
    "transform",
]

__version__ = "0.1.0"
