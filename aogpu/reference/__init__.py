"""Readable numpy mirrors of every GPU stage; tests hold the GPU to them.

``voxelize`` (exact closed triangle/box overlap), ``sweep``, ``encode``, the evaluation in
:mod:`aogpu.evaluate` (re-exported here), and ``bake``, which chains them like ``aogpu.bake``.
"""

from ..evaluate import (cap_form_factor, directed_occlusion, sample_trilinear,  # noqa: F401
                        volume_occlusion)
from .bake import bake  # noqa: F401
from .encode import encode  # noqa: F401
from .sweep import COMBINE_FUNCTIONS, sweep  # noqa: F401
from .voxelize import octant_seeds, triangles_touch_boxes, voxelize  # noqa: F401
