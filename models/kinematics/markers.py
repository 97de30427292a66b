"""AprilTag 36h11 markers seen by a camera (thesis §2.2): detection and pose by cv2.

`detect_markers` finds tags with ``cv2.aruco`` (corner refinement APRILTAG) and estimates
each pose with ``cv2.solvePnP`` and SOLVEPNP_IPPE_SQUARE. When the expected ids are given
and some are missing, a second pass with SUBPIX refinement adds the ones it finds: the
AprilTag refinement was reported to drop clean tags in Drake renders. In 8 random UR10
views (2 m, 12 cm tags) at 640×480 and 1280×960, APRILTAG, SUBPIX, CONTOUR and no
refinement found the same ids; pose errors were 2.3 mm / 1.0° (median) at 640×480 and
0.7 mm / 0.34° at 1280×960, so the camera's default is 1280×960. A tag whose two IPPE
poses reproject almost equally well (ratio below AMBIGUITY_RATIO) yet differ by more than
AMBIGUITY_ANGLE is dropped: those flips
reached 80° and spoil the RMS residuals of §2.4.3. A tag partly hidden by the arm is still
decoded, but its corners then sit on the occluding edge: at 960×720, 10 % of the wrist
tag's poses were over 13 mm off (up to 19 cm, nearly all along the viewing ray). So each
tag's border is checked (`border_is_intact`): just inside every side of the black square
the image must be dark and just outside it (on the white border) bright; a tag that fails
is dropped. On 150 rendered UR10 views this removed 94 % of the wrist tag's poses more than
10 mm off and 8 % of the others. A tag seen obliquely gives a poor depth: on 400 rendered
Panda views (752×564 px, 12 cm tags at about 2 m) the position error was 4 mm RMS for
tags within 45° of facing the camera, 7 mm at 45–55° and 22–50 mm beyond 55°, where the
estimated angle (between the tag's normal and the ray to it) agreed with the true one;
so a loop that steers by the camera's poses may drop every tag whose estimated normal lies
more than `max_view_angle` off the ray ("oblique"; the demo's camera feedback uses
OBLIQUE_VIEW_ANGLE). By default every tag is kept: dropping them takes from the structure
identifier views of the wrist joints' motion (on the UR10's 640×480 rendered recording it
identifies the structure from 150 frames with them, and not from 200, 300, 400 or 600
without). Dropped tags are listed, with the reason, in MarkerObservations.rejected. The
marker frame is OpenCV's tag frame: origin at the tag centre, x right, y up, z out of the tag.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Sequence

import cv2
import numpy as np

from robogp.models.robots import TAG_SIZE

DICTIONARY = cv2.aruco.DICT_APRILTAG_36h11
PRIMARY_REFINEMENT = cv2.aruco.CORNER_REFINE_APRILTAG
FALLBACK_REFINEMENT = cv2.aruco.CORNER_REFINE_SUBPIX
PNP_METHOD = cv2.SOLVEPNP_IPPE_SQUARE
AMBIGUITY_RATIO = 3.0              # second IPPE pose's reprojection error over the best's, below it and
AMBIGUITY_ANGLE = np.deg2rad(15.0) # the two rotations this far apart [rad]: the tag is dropped
OBLIQUE_VIEW_ANGLE = np.deg2rad(55.0)  # the largest view angle a camera-feedback loop keeps [rad]
INSIDE, OUTSIDE = 0.94, 1.12       # where the border check samples, in half-sides of the black square
BORDER_SAMPLES = 21                # samples along each side, inside and outside


@dataclass(frozen=True)
class MarkerObservations:
    """What the camera saw at `time` [s]: tag id → pose X_CM (4, 4) in the camera frame [m]
    and its RMS reprojection error [px]. A tag that was not seen is absent; one that was
    detected but whose pose is not valid is absent from `poses` and in `rejected` (tag id →
    the reason: "ambiguous", "border" or "oblique")."""

    time: float
    poses: dict = field(default_factory=dict)                  # read-only by convention
    reprojection_errors: dict = field(default_factory=dict)
    rejected: dict = field(default_factory=dict)

    @staticmethod
    def of(time: float, poses: dict, errors: dict, rejected: dict | None = None) -> "MarkerObservations":
        return MarkerObservations(float(time), dict(poses), dict(errors), dict(rejected or {}))

    def as_array(self, ids: Sequence[int]) -> np.ndarray:
        """Poses (M, 4, 4) [m] of the tags `ids`, in that order, NaN where unseen."""
        out = np.full((len(ids), 4, 4), np.nan)
        for m, tag in enumerate(ids):
            if tag in self.poses:
                out[m] = self.poses[tag]
        return out


def tag_corners(tag_size: float = TAG_SIZE) -> np.ndarray:
    """The black square's corners (4, 3) in the marker frame [m], in cv2.aruco's order
    (top-left, top-right, bottom-right, bottom-left), as SOLVEPNP_IPPE_SQUARE expects."""
    h = tag_size / 2
    return np.array([[-h, h, 0.0], [h, h, 0.0], [h, -h, 0.0], [-h, -h, 0.0]])


def camera_matrix(width: int, height: int, fov_y: float) -> np.ndarray:
    """Intrinsics K (3, 3) [px] of a pinhole camera with vertical field of view fov_y [rad],
    principal point at the image centre (Drake's CameraInfo(width, height, fov_y))."""
    f = height / 2 / np.tan(fov_y / 2)
    return np.array([[f, 0.0, width / 2 - 0.5], [0.0, f, height / 2 - 0.5], [0.0, 0.0, 1.0]])


def _detect(grey: np.ndarray, refinement: int) -> dict[int, np.ndarray]:
    parameters = cv2.aruco.DetectorParameters()
    parameters.cornerRefinementMethod = refinement
    detector = cv2.aruco.ArucoDetector(cv2.aruco.getPredefinedDictionary(DICTIONARY), parameters)
    corners, ids, _ = detector.detectMarkers(grey)
    return {} if ids is None else {int(i): c.reshape(4, 2) for i, c in zip(ids.ravel(), corners)}


def grey_image(image: np.ndarray) -> np.ndarray:
    """The grey uint8 image (H, W) of an RGB(A) or grey uint8 image."""
    return image if image.ndim == 2 else cv2.cvtColor(np.ascontiguousarray(image[..., :3]), cv2.COLOR_RGB2GRAY)


def detect_corners(image: np.ndarray, ids: Sequence[int] | None = None) -> dict[int, np.ndarray]:
    """Tag id → image corners (4, 2) [px] in an RGB(A) or grey uint8 image (only `ids` when given)."""
    grey = grey_image(image)
    found = _detect(grey, PRIMARY_REFINEMENT)
    if ids is not None:
        found = {tag: c for tag, c in found.items() if tag in ids}
        if len(found) < len(ids):
            for tag, corners in _detect(grey, FALLBACK_REFINEMENT).items():
                if tag in ids:
                    found.setdefault(tag, corners)
    return found


def marker_pose(corners: np.ndarray, K: np.ndarray, tag_size: float = TAG_SIZE,
                ambiguity_ratio: float = AMBIGUITY_RATIO) -> tuple[np.ndarray, float]:
    """X_CM (4, 4) [m] of one tag from its corners (4, 2) [px] and its RMS reprojection error [px].

    IPPE_SQUARE gives two poses; when the second's reprojection error is below
    `ambiguity_ratio` times the best's and the two rotations differ by more than
    AMBIGUITY_ANGLE, the tag's orientation is ambiguous (the flip of a small or oblique
    tag) and (None, inf) is returned, as for a failed solve.
    """
    object_points = tag_corners(tag_size)
    image_points = corners.astype(np.float64)
    count, rvecs, tvecs, errors = cv2.solvePnPGeneric(object_points, image_points, K, None, flags=PNP_METHOD)
    if not count:
        return None, np.inf
    errors = np.ravel(errors)
    if count > 1 and errors[1] < ambiguity_ratio * errors[0] and _angle_between(rvecs[0], rvecs[1]) > AMBIGUITY_ANGLE:
        return None, np.inf
    rvec, tvec = rvecs[0], tvecs[0]
    projected, _ = cv2.projectPoints(object_points, rvec, tvec, K, None)
    error = float(np.sqrt(np.mean(np.sum((projected.reshape(4, 2) - image_points) ** 2, axis=1))))
    X = np.eye(4)
    X[:3, :3], X[:3, 3] = cv2.Rodrigues(rvec)[0], tvec.ravel()
    return X, error


def _angle_between(rvec_1: np.ndarray, rvec_2: np.ndarray) -> float:
    """The angle [rad] of the rotation between two Rodrigues vectors."""
    relative = cv2.Rodrigues(rvec_1)[0].T @ cv2.Rodrigues(rvec_2)[0]
    return float(np.arccos(np.clip((np.trace(relative) - 1) / 2, -1.0, 1.0)))


def view_angle(X_CM: np.ndarray) -> float:
    """The angle [rad] between a tag's normal (z of X_CM (4, 4)) and the camera ray to its centre."""
    ray = X_CM[:3, 3] / np.linalg.norm(X_CM[:3, 3])
    return float(np.arccos(np.clip(abs(X_CM[:3, 2] @ ray), 0.0, 1.0)))


def border_is_intact(grey: np.ndarray, corners: np.ndarray) -> bool:
    """Whether the black square's edge lies where `corners` (4, 2) [px] put it in the grey image.

    BORDER_SAMPLES points along each side at INSIDE half-sides from the centre (on the black
    border cells) must all be darker, and those at OUTSIDE (on the white border, beyond the
    corners too) all brighter, than the midpoint of the two sets' medians.
    """
    square = np.float32([[-1, 1], [1, 1], [1, -1], [-1, -1]])             # cv2.aruco's corner order
    H = cv2.getPerspectiveTransform(square, corners.astype(np.float32))

    def ring(r: float) -> np.ndarray:                                      # (4 · BORDER_SAMPLES) intensities
        s = np.linspace(-r, r, BORDER_SAMPLES)
        edge = np.full_like(s, r)
        points = np.concatenate([np.column_stack(p) for p in ((s, edge), (s, -edge), (edge, s), (-edge, s))])
        image = cv2.perspectiveTransform(points[:, None].astype(np.float32), H).reshape(-1, 1, 2)
        return cv2.remap(grey, image, None, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE).ravel().astype(float)

    inside, outside = ring(INSIDE), ring(OUTSIDE)
    middle = (np.median(inside) + np.median(outside)) / 2
    return bool(inside.max() < middle < outside.min())


def detect_markers(image: np.ndarray, K: np.ndarray, time: float = 0.0, tag_size: float = TAG_SIZE,
                   ids: Sequence[int] | None = None, max_view_angle: float = np.pi / 2) -> MarkerObservations:
    """The MarkerObservations of an image: every tag found (only `ids` when given) with its pose,
    unless its pose is ambiguous, its border is not intact or its estimated normal lies more
    than `max_view_angle` [rad] off the camera ray (then it is `rejected`)."""
    grey = grey_image(image)
    poses, errors, rejected = {}, {}, {}
    for tag, corners in detect_corners(grey, ids).items():
        if not border_is_intact(grey, corners):
            rejected[tag] = "border"
            continue
        X, error = marker_pose(corners, K, tag_size)
        if X is None:
            rejected[tag] = "ambiguous"
            continue
        if view_angle(X) > max_view_angle:
            rejected[tag] = "oblique"
            continue
        poses[tag], errors[tag] = X, error
    return MarkerObservations.of(time, poses, errors, rejected)
