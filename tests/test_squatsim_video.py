"""Offscreen rendering and the MP4 writer (MUJOCO_GL=egl in CI)."""

import os
import subprocess
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent


def test_render_rollout_script_writes_a_non_blank_mp4(tmp_path):
    import imageio.v3 as iio

    out = tmp_path / "episode.mp4"
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    result = subprocess.run(
        [sys.executable, str(ROOT / "scripts" / "render_rollout.py"), "--out", str(out),
         "--time-limit", "0.3", "--width", "160", "--height", "120", "--seed", "0"],
        capture_output=True, text=True, env=env, timeout=300,
    )
    assert result.returncode == 0, result.stderr
    frames = iio.imread(out)
    # zero torque from a squat: the body falls, or the 0.3 s limit ends the episode at 15 steps
    assert frames.shape[1:] == (120, 160, 3)
    steps = int(result.stdout.split("steps=")[1].split()[0])
    assert frames.shape[0] == steps + 1
    assert frames.std() > 10  # not blank
    # the frames change: the body moves
    assert np.abs(frames[-1].astype(int) - frames[0].astype(int)).mean() > 0.5
