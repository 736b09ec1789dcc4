"""Writing rendered frames: an animated GIF (Pillow) or, where an encoder exists, an MP4.

GIF: one palette shared by all frames (built from a few of them), no dithering. The
renders are flat-shaded, so 255 colours lose little, and a shared palette plus no dither
keeps consecutive frames byte-identical where nothing moved; Pillow then stores only the
changed rectangle of each frame. A 6 s replay at 320x240 is well under 1 MB.

MP4: raw RGB piped into an ffmpeg binary: the one that the optional `imageio-ffmpeg`
package ships, else `ffmpeg` on PATH. Without either, a clear InputError that says how to
get one (or to write a .gif). Every frame has a duration; MP4 runs at a constant rate, so a
long frame is repeated.
"""
from __future__ import annotations

import shutil
import subprocess
from pathlib import Path
from typing import Sequence

import numpy as np
from PIL import Image

from treetamp.errors import InputError

FORMATS = (".gif", ".mp4")
GIF_TICK_MS = 10          # GIF durations are stored in hundredths of a second


def check_path(path: str | Path) -> str:
    """The format of an output path ('.gif' or '.mp4'), or InputError."""
    ext = Path(path).suffix.lower()
    if ext not in FORMATS:
        raise InputError(f"the replay is written as .gif or .mp4, not {ext or 'a file without extension'!r}",
                         str(path))
    if ext == ".mp4" and find_ffmpeg() is None:
        raise InputError(_NO_FFMPEG, str(path))
    return ext


_NO_FFMPEG = ("writing .mp4 needs an ffmpeg encoder, and none was found: "
              "`pip install imageio-ffmpeg` or put ffmpeg on PATH, or write a .gif instead")


def find_ffmpeg() -> str | None:
    try:
        import imageio_ffmpeg  # type: ignore[import-not-found]

        return imageio_ffmpeg.get_ffmpeg_exe()
    except Exception:          # noqa: BLE001 - not installed, or its binary missing: try PATH
        return shutil.which("ffmpeg")


def write_animation(frames: Sequence[np.ndarray], seconds: Sequence[float], path: str | Path) -> int:
    """Write frames (HxWx3 uint8), each shown for its seconds; returns the file size in bytes."""
    if not frames:
        raise ValueError("no frames to write")
    ext = check_path(path)
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    if ext == ".gif":
        write_gif(frames, seconds, path)
    else:
        write_mp4(frames, seconds, path)
    return Path(path).stat().st_size


def _palette(frames: Sequence[np.ndarray]) -> Image.Image:
    """A 255-colour palette from a strip of up to 8 frames spread over the replay."""
    pick = [frames[i] for i in np.linspace(0, len(frames) - 1, min(8, len(frames))).astype(int)]
    strip = Image.fromarray(np.concatenate(pick, axis=0))
    return strip.quantize(colors=255, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.NONE)


def write_gif(frames: Sequence[np.ndarray], seconds: Sequence[float], path: str | Path) -> None:
    pal = _palette(frames)
    images = [Image.fromarray(f).quantize(palette=pal, dither=Image.Dither.NONE) for f in frames]
    ms = [max(2, int(round(s * 1000 / GIF_TICK_MS))) * GIF_TICK_MS for s in seconds]
    images[0].save(path, save_all=True, append_images=images[1:], duration=ms, loop=0,
                   optimize=False, disposal=1)


def write_mp4(frames: Sequence[np.ndarray], seconds: Sequence[float], path: str | Path,
              fps: float = 25.0) -> None:
    exe = find_ffmpeg()
    if exe is None:
        raise InputError(_NO_FFMPEG, str(path))
    h, w = frames[0].shape[:2]
    if h % 2 or w % 2:                  # yuv420p needs even sides
        raise ValueError(f"MP4 frames need even width and height, got {w}x{h}")
    counts = _repeats(seconds, fps)
    last_err = ""
    for codec in ("libx264", "mpeg4"):  # mpeg4 for ffmpeg builds without x264
        cmd = [exe, "-y", "-loglevel", "error", "-f", "rawvideo", "-pix_fmt", "rgb24",
               "-s", f"{w}x{h}", "-r", f"{fps:g}", "-i", "-", "-c:v", codec, "-pix_fmt", "yuv420p",
               "-movflags", "+faststart", str(path)]
        proc = subprocess.Popen(cmd, stdin=subprocess.PIPE, stderr=subprocess.PIPE)
        try:
            for f, n in zip(frames, counts):
                data = np.ascontiguousarray(f, dtype=np.uint8).tobytes()
                for _ in range(n):
                    proc.stdin.write(data)          # type: ignore[union-attr]
            proc.stdin.close()                      # type: ignore[union-attr]
        except BrokenPipeError:
            pass
        err = proc.stderr.read().decode(errors="replace") if proc.stderr else ""
        if proc.wait() == 0:
            return
        last_err = err.strip().splitlines()[-1] if err.strip() else f"exit status {proc.returncode}"
    raise InputError(f"ffmpeg could not encode the MP4: {last_err}", str(path))


def _repeats(seconds: Sequence[float], fps: float) -> list[int]:
    """Frames per image at a constant rate, rounding so the total time drifts by < 1 frame."""
    out, t, shown = [], 0.0, 0
    for s in seconds:
        t += s
        n = max(1, int(round(t * fps)) - shown)
        out.append(n)
        shown += n
    return out
