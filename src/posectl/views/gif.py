"""The GIF encoder of the animation: one global palette and a frame-by-frame stream.

Figures are flat colours plus antialiased edges, drawn frame after frame over the same
background. So the GIF has one palette for all frames (the most frequent colours of a
few sample frames, with a lookup table from any colour to its index), and each frame
stores only the rectangle that changed since the last one, with the unchanged pixels
in it transparent. Frames are written as they come, so memory does not grow with the
run's length; Pillow's GIF encoder does the LZW.
"""

from __future__ import annotations

import struct
from typing import BinaryIO

import numpy as np
from numpy.typing import NDArray
from PIL import GifImagePlugin, Image

__all__ = ["GifStream", "Palette", "gif_durations_ms"]

_TRANSPARENT = 255  # the palette's last index: "unchanged since the last frame"


def gif_durations_ms(count: int, fps: int, hold_s: float) -> list[int]:
    """Per-frame delays in whole centiseconds (as ms) whose running sum follows the
    frame clock, so that 30 frames/s does not drift to 33."""
    ends = [round((index + 1) * 100 / fps) * 10 for index in range(count)]
    durations = [b - a for a, b in zip([0, *ends[:-1]], ends, strict=True)]
    durations[-1] += round(hold_s * 100) * 10
    return durations


def _pack(rgba: NDArray[np.uint8]) -> NDArray[np.uint32]:
    """RGBA pixels (height x width x 4, C-contiguous) as one 24-bit integer each,
    R + 256 G + 65536 B: the buffer read as 32-bit words (little-endian byte order,
    which numpy's "<u4" fixes) with alpha masked off, without a copy per channel."""
    words = np.ascontiguousarray(rgba).view("<u4")[..., 0]
    return np.asarray(words & 0xFFFFFF, dtype=np.uint32)


def _unpack(packed: NDArray[np.uint32]) -> NDArray[np.int32]:
    """The (R, G, B) columns of packed colours."""
    return np.stack([packed & 255, (packed >> 8) & 255, (packed >> 16) & 255], axis=1).astype(
        np.int32
    )


class Palette:
    """The GIF's one palette and the map from any RGB colour to its index.

    The palette is the 255 colours most frequent in a few sample frames, exactly:
    figures are flat colours plus antialiased edges, and a median cut would average
    the white background into a grey. Every other colour maps to its nearest entry;
    a 2^24 lookup table remembers each answer, so a frame costs one gather. (Pillow's
    own mapping to a given palette is approximate: white came out as 252.)
    """

    _UNKNOWN = 255  # not an index the palette hands out (that one is transparent)

    def __init__(self, samples: list[NDArray[np.uint8]]) -> None:
        """``samples``: RGBA frames to choose the colours from."""
        packed = np.concatenate([_pack(frame).ravel() for frame in samples])
        colours, counts = np.unique(packed, return_counts=True)
        top = colours[np.argsort(-counts, kind="stable")[:_TRANSPARENT]]
        self.colours = _unpack(top)
        self._lut = np.full(1 << 24, self._UNKNOWN, dtype=np.uint8)
        self._lut[top] = np.arange(len(top), dtype=np.uint8)

    def table(self) -> bytes:
        """The 256-entry global colour table (the last entries unused), RGB bytes."""
        return self.colours.astype(np.uint8).tobytes().ljust(256 * 3, b"\0")

    def indices(self, frame: NDArray[np.uint8]) -> NDArray[np.uint8]:
        """Palette index of each pixel of an RGBA frame (nearest colour, no dithering:
        flat colours stay flat, and unchanged pixels keep their index)."""
        packed = _pack(frame)
        result = self._lut[packed]
        missing = result == self._UNKNOWN
        if np.any(missing):
            new = np.unique(packed[missing])
            distance = ((_unpack(new)[:, None, :] - self.colours[None, :, :]) ** 2).sum(-1)
            self._lut[new] = np.argmin(distance, axis=1).astype(np.uint8)
            result = self._lut[packed]
        return result


class GifStream:
    """A looping GIF written frame by frame with one global palette.

    Pillow's ``save_all`` holds every frame until the end; this writes each frame's
    changed rectangle as it comes (Pillow's GIF encoder does the LZW).
    """

    def __init__(self, stream: BinaryIO, size: tuple[int, int], palette: Palette) -> None:
        self._stream = stream
        self._palette = palette
        self._previous: NDArray[np.uint8] | None = None
        self._pending: tuple[Image.Image, tuple[int, int]] | None = None
        self._pending_ms = 0
        width, height = size
        # Logical screen: global colour table of 256 entries (flags 0xF7).
        stream.write(b"GIF89a" + struct.pack("<HHBBB", width, height, 0xF7, 0, 0))
        stream.write(palette.table())
        # NETSCAPE2.0 application extension: loop forever.
        stream.write(b"!\xff\x0bNETSCAPE2.0\x03\x01\x00\x00\x00")

    def add(self, frame: NDArray[np.uint8], duration_ms: int) -> None:
        """Append an RGBA frame shown for ``duration_ms`` (whole centiseconds)."""
        indices = self._palette.indices(frame)
        if self._previous is None:
            crop, offset = indices, (0, 0)
        else:
            changed = indices != self._previous
            rows, cols = np.nonzero(changed)
            if len(rows) == 0:
                # Identical frames merge into one longer one.
                self._pending_ms += duration_ms
                return
            top, bottom = int(rows.min()), int(rows.max()) + 1
            left, right = int(cols.min()), int(cols.max()) + 1
            # Inside the changed rectangle, unchanged pixels are transparent: long runs
            # of one index, which LZW stores in a few bytes.
            crop = np.where(changed[top:bottom, left:right], indices[top:bottom, left:right],
                            np.uint8(_TRANSPARENT))  # fmt: skip
            offset = (left, top)
        self._flush()
        self._pending = (Image.fromarray(np.ascontiguousarray(crop)), offset)
        self._pending_ms = duration_ms
        self._previous = indices

    def _flush(self) -> None:
        if self._pending is None:
            return
        crop, offset = self._pending
        # Disposal 1: leave the frame in place; the next one paints only what changed.
        chunks = GifImagePlugin.getdata(crop, offset, duration=self._pending_ms, disposal=1,
                                        transparency=_TRANSPARENT)  # fmt: skip
        for chunk in chunks:
            self._stream.write(chunk)
        self._pending = None

    def close(self) -> None:
        """Write the last frame and the trailer."""
        self._flush()
        self._stream.write(b";")
