"""Random streams: one independent `numpy.random.Generator` per concern, derived from one seed.

A world trace depends only on (room, cameras, crowd size, motion settings, seed); the streams are
spawned from `SeedSequence(seed)` in a fixed order, so that changing the camera set never changes
how people walk (common random numbers), and the tracker's own randomness never changes the world.
"""

from __future__ import annotations

import zlib
from collections.abc import Sequence

import numpy as np

STREAMS = ("object", "crowd", "camera_noise", "priors", "tracker", "scanline")


def streams(seed: int) -> dict[str, np.random.Generator]:
    """Independent generators, one per name in `STREAMS`, for this seed."""
    children = np.random.SeedSequence(seed).spawn(len(STREAMS))
    return {
        name: np.random.Generator(np.random.PCG64(ss))
        for name, ss in zip(STREAMS, children, strict=True)
    }


def stream(seed: int, name: str) -> np.random.Generator:
    """The one generator `name` of `streams(seed)`."""
    return streams(seed)[name]


def camera_streams(seed: int, name: str, camera_ids: Sequence[str]) -> list[np.random.Generator]:
    """One generator per camera, children of stream `name` keyed by the mount id (its CRC-32), so
    that a camera's randomness does not depend on which other cameras are in the set."""
    children = np.random.SeedSequence(seed).spawn(len(STREAMS))
    ss = children[STREAMS.index(name)]  # the seed sequence of stream(seed, name)
    return [
        np.random.Generator(
            np.random.PCG64(
                np.random.SeedSequence(
                    ss.entropy, spawn_key=(*ss.spawn_key, zlib.crc32(cid.encode()))
                )
            )
        )
        for cid in camera_ids
    ]


def run_seed(base_seed: int, run_index: int) -> int:
    """World seed of run r of a sweep: the same r gives the same seed for every configuration."""
    ss = np.random.SeedSequence(entropy=base_seed, spawn_key=(run_index,))
    return int(ss.generate_state(1, dtype=np.uint64)[0] >> np.uint64(1))
