"""data.crop: the road region of a forward-view scene, in training (folders, the generator's scenes) and predict."""

import cv2
import numpy as np
import pytest

from roadsense import config
from roadsense.vision import folder, scene, synth
from roadsense.vision.crop import Crop, RoadRegion, from_cfg
from roadsense.vision.data import load_originals

REGION = RoadRegion()
ROAD, SKY, VERGE, CAR = (200, 30, 30), (90, 140, 230), (40, 120, 30), (20, 20, 20)


def write_flat_scene(path, h=240, w=320, margin=0.05, shift=0.0):
    """A scene in flat colours: sky, verges, the road a trapezoid wider than data.road_region by `margin` of the
    width at each corner, a car beyond the region's far edge and a bonnet below its near edge."""
    img = np.empty((h, w, 3), np.uint8)
    img[:] = VERGE
    img[: int(0.45 * h)] = SKY
    c = REGION.corners(h, w)
    road = c + np.array([[-margin * w + shift * w, -0.1 * h], [margin * w + shift * w, -0.1 * h],
                         [margin * w, 0.08 * h], [-margin * w, 0.08 * h]], np.float32)
    cv2.fillConvexPoly(img, np.round(road).astype(np.int32), ROAD)
    cv2.rectangle(img, (int(0.45 * w), int(0.5 * h)), (int(0.55 * w), int(REGION.top * h) - 3), CAR, -1)
    img[int(REGION.bottom * h) + 3:] = CAR
    assert cv2.imwrite(str(path), img[..., ::-1])
    return img


def test_the_road_crop_of_a_written_scene_sees_only_road_and_the_centre_square_does_not(tmp_path):
    for name in ("asphalt", "gravel"):
        (tmp_path / name).mkdir()
        for k in range(3):
            write_flat_scene(tmp_path / name / f"{k}.png", h=240 + 40 * k, w=320 + 60 * k, shift=0.01 * k)
    for rectify in (True, False):
        crop = Crop("road", region=RoadRegion(rectify=rectify))
        imgs, labels, names, _ = folder.load_folder(tmp_path, 32, min_per_class=1, crop=crop)
        assert imgs.shape == (6, 32, 32, 3) and names == ["asphalt", "gravel"]
        assert np.abs(imgs.astype(int) - ROAD).max() <= 2, f"rectify={rectify}: the crop sees something else"
    centre, *_ = folder.load_folder(tmp_path, 32, min_per_class=1)
    assert (np.abs(centre.astype(int) - ROAD).max(axis=-1) > 40).mean() > 0.3     # sky, verge and car in the square


def test_a_box_crop_takes_those_fractions_and_the_centre_square_is_the_default():
    img = np.zeros((100, 200, 3), np.uint8)
    img[20:60, 50:150] = 255
    out = Crop("box", (0.25, 0.2, 0.75, 0.6))(img, 16)
    assert out.shape == (16, 16, 3) and out.min() == 255
    assert np.array_equal(Crop()(img, 50), cv2.resize(img[:, 50:150], (50, 50), interpolation=cv2.INTER_AREA))


def test_rectifying_undoes_the_perspective_of_a_ground_plane():
    """A square chequerboard warped onto the region's trapezoid comes back square from the road crop."""
    board = ((np.indices((256, 256)) // 32).sum(0) % 2 * 255).astype(np.uint8)
    board = np.repeat(board[..., None], 3, 2)
    h, w = 900, 1200            # the far edge 240 px wide: the photo keeps the board's detail there
    warp = cv2.getPerspectiveTransform(np.float32([[0, 0], [256, 0], [256, 256], [0, 256]]), REGION.corners(h, w))
    photo = cv2.warpPerspective(board, warp, (w, h), flags=cv2.INTER_LINEAR)
    back = Crop("road")(photo, 64)
    want = cv2.resize(board, (64, 64), interpolation=cv2.INTER_AREA)
    assert np.abs(back.astype(int) - want).mean() < 12       # edges blur a little; a misplaced cell is 255
    assert np.abs(Crop()(photo, 64).astype(int) - want).mean() > 60


@pytest.mark.parametrize("size", [32, 64])
def test_generator_scenes_keep_the_road_region_on_visible_road(size):
    for road in synth.ROAD_TYPES:
        for seed in range(12):
            img, road_mask = scene.generate_scene(road, size, seed, with_mask=True)
            assert img.shape == (scene.HEIGHT * size, scene.WIDTH * size, 3) and img.dtype == np.uint8
            inside = REGION.mask(*road_mask.shape)
            assert road_mask[inside].all(), (road, seed)
            assert (~road_mask).mean() > 0.3            # sky, verges, vehicles, bonnet: a scene, not a close-up
    a, b = scene.generate_scene("gravel", size, 3), scene.generate_scene("gravel", size, 3)
    assert np.array_equal(a, b) and not np.array_equal(a, scene.generate_scene("gravel", size, 4))


def test_data_scene_trains_on_the_crop_of_generator_scenes():
    cfg = config.load(["preset=tiny", "data.scene=true", "data.crop=road"])
    imgs, labels, classes, meta = load_originals(cfg)
    size = cfg.data.image_size
    assert imgs.shape == (4 * cfg.data.originals_per_class, size, size, 3) and meta["crop"] == "road (rectified)"
    assert meta["sources"][0]["scene"] is True
    seed = synth.image_seed(cfg.data.seed, synth.ROAD_TYPES.index(classes[0]), 0)
    crop = from_cfg(cfg.data)
    assert np.array_equal(imgs[0], crop(scene.generate_scene(classes[0], size, seed, crop.region), size))
    flat, *_ = load_originals(config.load(["preset=tiny", "data.crop=road"]))   # surface photos are used whole
    assert np.array_equal(flat[0], synth.generate_image(classes[0], size, seed))
