"""BVH motion files: read, write, and forward kinematics (NumPy, float64).

A BVH file has a HIERARCHY (joints with an OFFSET from their parent, a list of
CHANNELS, and optional End Sites) and a MOTION block (one line of channel
values per frame). Rotation channels are applied in the order they are listed,
each about its own (rotated) axis: ``Zrotation Yrotation Xrotation`` means
``R = Rz @ Ry @ Rx``. Any order and any mix of position and rotation channels
is accepted. A joint's local translation is its OFFSET plus its position
channels (CMU files have a zero root offset, so this is the usual convention).

Every syntax error names the line and what was expected; nothing is read
silently wrong (wrong channel counts, missing values, NaN...).

Limits. Hostile or broken files are refused with a :class:`BVHError` that names
the limit, before the work the limit bounds is done (no recursion either: the
hierarchy is parsed and written with an explicit stack):

- ``MAX_FILE_BYTES`` (256 MiB): the file size, checked before reading (and the
  length of the text given to :func:`parse_bvh`).
- ``MAX_JOINTS`` (1024): joints, so also the nesting depth; forward kinematics
  costs a few matrix products per joint and frame.
- ``MAX_FRAMES`` (10**6): frames; at least one frame, and at least one channel.
- ``MAX_VALUES`` (10**7): frames x channels (the motion array, 80 MB) and
  frames x joints (the ``[T, J, 3, 3]`` arrays of forward kinematics), checked
  from the header before any value is read.
- ``MAX_ABS_VALUE`` (1e6): ``|x|`` of every OFFSET, End Site OFFSET and channel
  value (file units or degrees), so forward kinematics is always finite
  (``|position| < (MAX_JOINTS + 1) * 2 * sqrt(3) * MAX_ABS_VALUE``, about 4e9).
- ``MIN_FRAME_TIME``, ``MAX_FRAME_TIME`` (1e-5 s, 1e3 s): the frame time, so
  the frame rate is finite and positive (100 kHz down to one frame in 17 min).
- at most 6 distinct channels per joint, distinct joint names, names without
  braces, at most one End Site per joint.

The writer checks a motion with :func:`validate_bvh_motion` (the same limits,
plus names it can write and a joint order it writes unchanged), so whatever it
accepts reads back: ``parse_bvh(format_bvh(m))`` has the same names, parents,
channels and End Sites, the exact frame time, and the values to the printed
precision (at most ``MAX_PRECISION``, 12 decimals). Files are Latin-1 both ways.

The package's modules, by role: ``motion`` (:class:`BVHMotion`, :class:`BVHError`,
``CHANNEL_NAMES``), ``read`` (the tokenizer and :func:`parse_bvh`, :func:`read_bvh`),
``kinematics`` (:func:`local_transforms`, :func:`bvh_positions`) and ``write``
(:func:`validate_bvh_motion`, :func:`format_bvh`, :func:`write_bvh`). The limits live here,
and those modules read them from here at call time, so changing one (``bvh.MAX_JOINTS =
...``) changes what both the reader and the writer accept.

Taught in ``notebooks/02_motion_data.ipynb``.
"""

from __future__ import annotations

from .kinematics import bvh_positions, local_transforms
from .motion import CHANNEL_NAMES, BVHError, BVHMotion
from .read import parse_bvh, read_bvh
from .write import format_bvh, validate_bvh_motion, write_bvh

BVHError.__module__ = __name__  # its public home, as tracebacks and docs name it

MAX_FILE_BYTES = 256 * 2**20
MAX_JOINTS = 1024
MAX_FRAMES = 1_000_000
MAX_VALUES = 10_000_000
MAX_ABS_VALUE = 1e6
MIN_FRAME_TIME = 1e-5
MAX_FRAME_TIME = 1e3
# decimals the writer may print: 10**7 values of up to 22 characters ("-1000000." and 12
# decimals and a space) stay under MAX_FILE_BYTES; format_bvh checks the length anyway
MAX_PRECISION = 12

__all__ = [
    "BVHMotion",
    "BVHError",
    "CHANNEL_NAMES",
    "MAX_FILE_BYTES",
    "MAX_JOINTS",
    "MAX_FRAMES",
    "MAX_VALUES",
    "MAX_ABS_VALUE",
    "MIN_FRAME_TIME",
    "MAX_FRAME_TIME",
    "MAX_PRECISION",
    "parse_bvh",
    "read_bvh",
    "local_transforms",
    "bvh_positions",
    "validate_bvh_motion",
    "format_bvh",
    "write_bvh",
]
