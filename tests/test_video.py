"""Offscreen video of a record: readable mp4, frame count, motion, failed rotor marked."""

import imageio_ffmpeg
import numpy as np
import pytest

from hexfail_mj.sim.flight import FlightConfig, fly
from hexfail_mj.viz.video import frame_times, render_video


def read_frames(path):
    gen = imageio_ffmpeg.read_frames(str(path))
    meta = next(gen)
    w, h = meta["size"]
    return meta, np.stack([np.frombuffer(f, np.uint8).reshape(h, w, 3) for f in gen])


@pytest.fixture(scope="module")
def video(tmp_path_factory):
    rec = fly(FlightConfig(failed=(1, 3, 5), at_s=0.5, duration_s=1.5))
    path = tmp_path_factory.mktemp("v") / "case5.mp4"
    info = render_video(rec, path, width=160, height=120, fps=10, verdict_text="yaw_sacrificed")
    return rec, path, info


def test_frame_count_and_size(video):
    rec, path, info = video
    meta, frames = read_frames(path)
    assert meta["fps"] == 10 and frames.shape[1:] == (120, 160, 3)
    assert len(frames) == info["frames"] == len(frame_times(rec.t_s[-1], 10)) == 16


def test_frames_change(video):
    _, path, _ = video
    _, frames = read_frames(path)
    diffs = [np.abs(frames[i + 1].astype(int) - frames[i]).mean() for i in range(len(frames) - 1)]
    assert min(diffs) > 0.05  # the HUD clock alone changes every frame


def red_pixels(img):
    """Pixels of the failed-rotor red: saturated red hue (the live rotors are amber, r ~ g)."""
    r, g, b = img[..., 0].astype(int), img[..., 1].astype(int), img[..., 2].astype(int)
    return int(np.sum((r > 80) & (r > 3 * g + 20) & (r > 3 * b + 20)))


def test_failed_rotors_marked_after_kill(video):
    """Frames before the kill show no failed-rotor red; frames after show it."""
    _, path, _ = video
    _, frames = read_frames(path)
    assert red_pixels(frames[2]) < 5  # t = 0.2 s, before the kill at 0.5 s
    assert red_pixels(frames[10]) > 50  # t = 1.0 s


def test_no_partial_file_on_failure(tmp_path, monkeypatch):
    """An encoder that dies half-way leaves neither the video nor its temporary file."""
    import mediapy

    def broken_write(path, frames, **kw):
        with open(path, "wb") as f:
            f.write(b"half a video")
        raise OSError("disk full")

    monkeypatch.setattr(mediapy, "write_video", broken_write)
    rec = fly(FlightConfig(duration_s=0.2))
    with pytest.raises(OSError, match="disk full"):
        render_video(rec, tmp_path / "x.mp4", width=160, height=120, fps=10)
    assert list(tmp_path.iterdir()) == []
