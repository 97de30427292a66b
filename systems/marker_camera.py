"""MarkerCamera: AprilTag 36h11 marker poses from a rendered colour image (thesis §2.2)."""

from __future__ import annotations

from typing import Iterable

import numpy as np
from numpy.typing import ArrayLike
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import Context, LeafSystem, State
from pydrake.systems.sensors import ImageRgba8U

from robogp.models.kinematics.markers import MarkerObservations, detect_markers
from robogp.models.robots import TAG_SIZE


class MarkerCamera(LeafSystem):
    """Detects AprilTags in an image and estimates their poses in the camera frame.

    .. pydrake_system::

        name: MarkerCamera
        input_ports:
        - color_image
        output_ports:
        - marker_observations

    color_image: an ImageRgba8U (an RgbdSensor's colour output); marker_observations: a
    MarkerObservations (time [s], tag id → X_CM (4, 4) [m], reprojection error [px]); a
    tag not seen is absent; one detected with an invalid pose (ambiguous, oblique, or its border
    not intact: partly hidden) is absent from the poses and listed in `rejected` with the
    reason. K: intrinsics (3, 3) [px] of the sensor; ids: the tags to
    report (all when None; given, missed ids get a SUBPIX fallback pass); tag_size: the
    black square's side [m]. Discrete: detects every `period` seconds.
    """

    def __init__(self, K: ArrayLike, period: float, ids: Iterable[int] | None = None, tag_size: float = TAG_SIZE,
                 max_view_angle: float = np.pi / 2):
        super().__init__()
        K = np.asarray(K, dtype=np.float64)
        if K.shape != (3, 3) or not period > 0:
            raise ValueError(f"K, period: expected intrinsics (3, 3) and a positive period [s], "
                             f"got {K.shape}, {period!r}")
        self._K, self._tag_size, self._max_view_angle = K, float(tag_size), float(max_view_angle)
        self._ids = None if ids is None else tuple(int(i) for i in ids)
        self._image = self.DeclareAbstractInputPort("color_image", AbstractValue.Make(ImageRgba8U()))
        self._observations = self.DeclareAbstractState(AbstractValue.Make(MarkerObservations(-1.0)))
        self.DeclarePeriodicUnrestrictedUpdateEvent(period, 0.0, self._update)
        self.DeclareStateOutputPort("marker_observations", self._observations)

    def _update(self, context: Context, state: State) -> None:
        rgba = self._image.Eval(context).data
        observations = detect_markers(rgba, self._K, context.get_time(), self._tag_size, self._ids,
                                      self._max_view_angle)
        state.get_mutable_abstract_state(self._observations).set_value(observations)
