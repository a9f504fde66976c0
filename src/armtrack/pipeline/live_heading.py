"""The kinematics layer's causal heading correction, run off the capture path.

:class:`armtrack.kinematics.joint_model.OnlineElbowOrHingeCorrector` (the default, ``joint="elbow"``:
the 2-DoF elbow, flexion + pronation, or the hinge where the last minute of motion is one) or
:class:`armtrack.kinematics.heading.OnlineHeadingCorrector` (``joint="hinge"``) removes the
forearm's heading drift relative to the upper arm from the elbow's kinematic constraint. Its update
is cheap except when it (re-)estimates the joint axes from the motion so far, which can take a large
fraction of a second: done inline, that would stall capture and the UI.

:class:`BackgroundHeadingCorrector` therefore runs it in its own thread: :meth:`submit` queues one pair
of orientations and returns at once; the worker updates :attr:`delta_rad` (rad, rotation about world z
applied on the left of the forearm orientation). The live solver applies the latest ``delta_rad``; the
heading offset changes over tens of seconds, so using a value a few samples old costs nothing. A full
queue (worker busy estimating axes for longer than ``queue_size`` samples) drops the oldest input
and counts it in :attr:`dropped`.
"""

from __future__ import annotations

import logging
import queue
import threading
from typing import Any

log = logging.getLogger(__name__)


class BackgroundHeadingCorrector:
    """OnlineHeadingCorrector in a worker thread (see module docstring). ``dt_s``: sample period (s)."""

    def __init__(
        self, dt_s: float, *, joint: str = "elbow", queue_size: int = 512, **corrector_kwargs: Any
    ) -> None:
        if joint == "elbow":
            from armtrack.kinematics.joint_model import OnlineElbowOrHingeCorrector

            self.corrector: Any = OnlineElbowOrHingeCorrector(dt_s, **corrector_kwargs)
        elif joint == "hinge":
            from armtrack.kinematics.heading import OnlineHeadingCorrector

            self.corrector = OnlineHeadingCorrector(dt_s, dof=1, **corrector_kwargs)
        else:
            raise ValueError(f"unknown joint model {joint!r}; expected 'elbow' or 'hinge'")
        self.joint = joint
        self.delta_rad = 0.0
        #: whether the corrector has started correcting (it first learns the joint axes from the motion)
        self.initialized = False
        self.dropped = 0
        self.updates = 0
        #: failed updates so far, and the latest update's error ("" when it worked)
        self.failures = 0
        self.error: str = ""
        self._queue: queue.Queue[tuple[Any, ...] | None] = queue.Queue(maxsize=queue_size)
        self._thread = threading.Thread(target=self._run, name="heading-corrector", daemon=True)
        self._thread.start()

    def submit(
        self, q_u: Any, q_f: Any, gyr_u: Any, gyr_f: Any, acc_u: Any, acc_f: Any, dt_s: float | None
    ) -> None:
        """Queue one sample pair (``q_world_from_*`` (4,), rad/s, m/s^2); never blocks."""
        item = (q_u, q_f, gyr_u, gyr_f, acc_u, acc_f, dt_s)
        while True:
            try:
                self._queue.put_nowait(item)
                return
            except queue.Full:
                try:
                    self._queue.get_nowait()
                    self._queue.task_done()
                    self.dropped += 1
                except queue.Empty:
                    continue

    def _run(self) -> None:
        while True:
            item = self._queue.get()
            try:
                if item is None:
                    return
                self.corrector.update(*item)
                self.delta_rad = float(self.corrector.delta_rad)
                self.initialized = bool(self.corrector.initialized)
                self.updates += 1
                self.error = ""  # the latest update worked
            except Exception as exc:  # keep the last good offset; log the first failure
                if not self.failures:
                    log.warning("heading correction failed (%s); keeping the last offset", exc)
                self.failures += 1
                self.error = str(exc)
            finally:
                self._queue.task_done()

    @property
    def status(self) -> str:
        """One line for the user: is the forearm's heading corrected yet, or why not."""
        if self.error:
            kept = "keeping the last offset" if self.initialized else "angles uncorrected"
            return f"elbow heading: the latest update failed ({self.error}); {kept}"
        if not self.initialized:
            until = (
                "until then the forearm's heading is only the start guess that bends the elbow least"
                if self.joint == "elbow"
                else "angles uncorrected until then"
            )
            return (
                "elbow heading: learning the elbow's axes from the motion (move the upper arm in several"
                f" directions while bending the elbow); {until}"
            )
        if getattr(self.corrector, "heading_held", False):
            return (
                "elbow heading: held where it was: the latest fit of the elbow's axes did not explain the"
                " motion it was fitted on (keep moving: a fit that does, or the comparison with the hinge"
                " model, takes over)"
            )
        if getattr(self.corrector, "axes_identified", True) is False:
            return (
                "elbow heading: corrected from the elbow's constraint, but the motion so far has not"
                " identified the elbow's axes (move the upper arm in several directions while bending the"
                " elbow); until then the heading rests on the guess that bends the elbow least and can be far"
                " off"
            )
        if getattr(self.corrector, "hinge_rejected", False):
            return (
                "elbow heading: corrected from the joint centre's acceleration alone: the motion fits no"
                " hinge or elbow axes (is a band loose or off its segment?)"
            )
        if getattr(self.corrector, "from_joint_centre", False):
            return (
                "elbow heading: corrected provisionally from the joint centre's acceleration (the"
                " elbow's axes are not fitted yet: keep moving)"
            )
        if getattr(self.corrector, "provisional", False):
            return (
                "elbow heading: corrected provisionally from the elbow's constraint (the first fit of its"
                " axes; confirmed once a second fit with more motion agrees: keep moving)"
            )
        moves = list(getattr(self.corrector, "axes_moves", ()))
        if moves:
            t_s, deg = moves[-1]
            return (
                "elbow heading: corrected from the elbow's constraint; its axes moved by"
                f" {deg:.0f} deg {t_s:.0f} s into the session: a band slid or was put back"
                " (followed; recalibrate if you use a calibration)"
            )
        if getattr(self.corrector, "model", None) == "hinge":
            return (
                "elbow heading: corrected from the elbow's constraint (hinge model: the forearm has not"
                " turned about its own axis in the last minute)"
            )
        return "elbow heading: corrected from the elbow's constraint"

    def flush(self) -> None:
        """Wait until everything queued so far is processed (tests, offline replay)."""
        self._queue.join()

    def close(self) -> None:
        """Stop the worker (after what is queued)."""
        self._queue.put(None)
        self._thread.join(2.0)
