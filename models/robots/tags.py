"""AprilTag 36h11 textures: generated with ``cv2.aruco`` and shipped as PNGs under ``tags/``.

Each PNG is the tag's 8 × 8 black-bordered cell grid (TAG_PIXELS px) padded with a white
border of one cell on every side. On a plate of side TAG_PLATE_SIZE the black square
measures TAG_SIZE: that is the tag size a pose estimator needs.
Regenerate with ``python -m robogp.models.robots.tags``.
"""

from pathlib import Path

import cv2
import numpy as np

TAG_DIRECTORY = Path(__file__).resolve().parent / "tags"
NUM_TAG_IMAGES = 24                                   # ids 0..23 are shipped
TAG_PIXELS = 160                                      # black square side in the PNG [px]
TAG_BORDER_PIXELS = 20                                # white border on each side [px]
TAG_SIZE = 0.12                                       # black square side [m]
TAG_PLATE_SIZE = TAG_SIZE * (TAG_PIXELS + 2 * TAG_BORDER_PIXELS) / TAG_PIXELS   # 0.15 m
TAG_PLATE_THICKNESS = 0.004                           # [m]


def tag_png(tag_id: int) -> Path:
    """Path of the shipped PNG of AprilTag 36h11 `tag_id`."""
    if not 0 <= tag_id < NUM_TAG_IMAGES:
        raise ValueError(f"tag_id: expected an int in [0, {NUM_TAG_IMAGES}), got {tag_id!r}")
    return TAG_DIRECTORY / f"tag36h11_{tag_id}.png"


def tag_image(tag_id: int) -> np.ndarray:
    """Grey image (uint8) of AprilTag 36h11 `tag_id` with its white border."""
    dictionary = cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_APRILTAG_36h11)
    marker = cv2.aruco.generateImageMarker(dictionary, tag_id, TAG_PIXELS)
    b = TAG_BORDER_PIXELS
    return cv2.copyMakeBorder(marker, b, b, b, b, cv2.BORDER_CONSTANT, value=255)


def write_tag_pngs(directory: Path = TAG_DIRECTORY) -> list[Path]:
    """Write the PNGs of tags 0..NUM_TAG_IMAGES-1 into `directory`; return their paths."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    paths = [directory / tag_png(i).name for i in range(NUM_TAG_IMAGES)]
    for i, path in enumerate(paths):
        cv2.imwrite(str(path), tag_image(i))
    return paths


if __name__ == "__main__":
    write_tag_pngs()
