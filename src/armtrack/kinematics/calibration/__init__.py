"""Sensor-to-segment calibration: where each Myo sits on its segment, and where the body faces.

A :class:`Calibration` holds, for each band, the constant rotation ``q_<segment>_from_<sensor>``
from the band's sensor frame to the ISB segment frame (Y along the segment pointing proximally, X
anterior, Z lateral; see ``docs/conventions.md``), the reference heading (the body's forward
direction in the world frame), segment lengths and which arm. Segment frames follow from the sensor
orientations as::

    q_world_from_humerus = q_world_from_upper * conj(q_humerus_from_upper_sensor)

Ways to obtain one (all tolerant to any twist of the band about the arm, either way round, and any
position along the segment — position does not matter for orientation):

* static poses (:mod:`.static`): :func:`calibrate_static` ``pose="hanging"`` (gravity gives each
  segment's long axis ``Y``) or ``pose="tpose"`` (humerus ``Z``, forearm ``-X`` and the reference
  heading), and :func:`calibrate_two_poses` (hanging + T-pose: the full frames).
* functional movements (:mod:`.functional`): :func:`calibrate_functional`: elbow flexion-extension
  gives the flexion axis (humerus ``Z``) in both sensor frames; forearm pronation-supination gives the
  forearm ``Y`` in the forearm sensor frame. Combine with a static pose (``base``) or with the default
  mounting.
* :func:`auto_calibration` (:mod:`.auto`): from the recording itself (the default of
  ``armtrack process``).

Left arm: every computation runs on a *mirrored* arm (:func:`mirror_quat`, :func:`mirror_vectors`;
the convention is in :mod:`.model`). Saved as a small versioned JSON (:mod:`.io`:
:func:`save_calibration`, :func:`load_calibration`).

The package, each module depending only on those before it:

* ``model``: the :class:`Calibration` record, the left-arm mirror, frame and axis helpers, and the
  thresholds shared by the methods;
* ``static``, ``functional``, ``io``: the static poses, the functional movements (with the gyro-only
  hinge fit), the JSON file;
* ``auto``: the automatic calibration (uses ``functional`` for its gyro-only path).

Every public name is re-exported here: import from ``armtrack.kinematics.calibration``.
"""

from __future__ import annotations

from armtrack.kinematics.calibration.auto import auto_calibration, elbow_angles_from_quat_mean
from armtrack.kinematics.calibration.functional import (
    calibrate_functional,
    hinge_axes_from_gyro,
    resolve_flexion_signs,
)
from armtrack.kinematics.calibration.io import (
    CALIBRATION_VERSION,
    calibration_from_dict,
    calibration_to_dict,
    load_calibration,
    save_calibration,
)
from armtrack.kinematics.calibration.model import (
    SIDES,
    Calibration,
    align_axis,
    axis_in_sensor,
    mirror_quat,
    mirror_vectors,
    mounting_twist,
    quat_segment_from_axes,
)
from armtrack.kinematics.calibration.static import calibrate_static, calibrate_two_poses

#: The public API; the thresholds and constants live in (and are read from) the submodules.
__all__ = [
    "CALIBRATION_VERSION",
    "SIDES",
    "Calibration",
    "align_axis",
    "auto_calibration",
    "axis_in_sensor",
    "calibrate_functional",
    "calibrate_static",
    "calibrate_two_poses",
    "calibration_from_dict",
    "calibration_to_dict",
    "elbow_angles_from_quat_mean",
    "hinge_axes_from_gyro",
    "load_calibration",
    "mirror_quat",
    "mirror_vectors",
    "mounting_twist",
    "quat_segment_from_axes",
    "resolve_flexion_signs",
    "save_calibration",
]
