"""Augmentation (albumentations): each of the paper's transforms has its own probability; 0 turns it off.

The paper lists flips, 90-degree rotations, brightness/contrast, Gaussian blur and noise, gamma, zoom,
affine shift, elastic deformation and crop-resize.
"""

from __future__ import annotations

import albumentations as A


def random_crop(crop_size: int) -> A.Compose:
    """A ``crop_size`` square at a random place of the image (zero-padded first when the image is smaller);
    the training crops of native-resolution runs, which keep the image's own pixel size."""
    return A.Compose(
        [
            A.PadIfNeeded(min_height=crop_size, min_width=crop_size, border_mode=0, fill=0, fill_mask=0),
            A.RandomCrop(height=crop_size, width=crop_size),
        ]
    )


def build_train_transform(
    image_size: int | None, crop_size: int | None, augment: dict | None, seed: int | None = None
) -> A.Compose | None:
    """The training transform: a random ``crop_size`` crop (when set), then the paper's augmentation at the
    crop's size (or ``image_size``). None when there is neither a crop nor any augmentation."""
    size = crop_size or image_size
    aug = build_augmentation(size, **(augment or {})) if augment else None
    steps = ([random_crop(crop_size)] if crop_size else []) + ([aug] if aug is not None else [])
    return A.Compose(steps, seed=seed) if steps else None


def build_augmentation(
    image_size: int | None,
    hflip: float = 0.5,
    vflip: float = 0.5,
    rotate90: float = 0.5,
    brightness_contrast: float = 0.5,
    blur: float = 0.2,
    noise: float = 0.2,
    gamma: float = 0.3,
    zoom: float = 0.3,
    shift: float = 0.3,
    elastic: float = 0.1,
    crop_resize: float = 0.3,
    zoom_range: tuple[float, float] = (0.85, 1.15),
    shift_fraction: float = 0.08,
    seed: int | None = None,
) -> A.Compose | None:
    """Training augmentation on (H, W) float32 images in [0, 1] and uint8 masks.

    Returns None when every probability is 0 (no augmentation). albumentations draws from its own generator,
    not numpy's or torch's, so ``seed`` is what makes augmented runs repeatable.
    """
    if image_size is None and crop_resize > 0:
        raise ValueError("crop_resize augmentation needs a fixed output size: set image_size or crop_size")
    size = (image_size, image_size) if image_size is not None else None
    steps = [
        (hflip, lambda p: A.HorizontalFlip(p=p)),
        (vflip, lambda p: A.VerticalFlip(p=p)),
        (rotate90, lambda p: A.RandomRotate90(p=p)),
        (brightness_contrast, lambda p: A.RandomBrightnessContrast(0.15, 0.15, p=p)),
        (blur, lambda p: A.GaussianBlur(blur_limit=(3, 5), p=p)),
        (noise, lambda p: A.GaussNoise(std_range=(0.01, 0.04), p=p)),
        (gamma, lambda p: A.RandomGamma(gamma_limit=(80, 120), p=p)),
        (zoom, lambda p: A.Affine(scale=tuple(zoom_range), p=p)),
        (shift, lambda p: A.Affine(translate_percent=(-shift_fraction, shift_fraction), p=p)),
        (elastic, lambda p: A.ElasticTransform(alpha=20.0, sigma=5.0, p=p)),
        (crop_resize, lambda p: A.RandomResizedCrop(size=size, scale=(0.6, 1.0), p=p)),
    ]
    transforms = [make(p) for p, make in steps if p > 0]
    return A.Compose(transforms, seed=seed) if transforms else None
