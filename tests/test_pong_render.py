"""MP4 of an episode from scripts/render_pong.py: frame count and non-blank frames."""

import importlib.util
from pathlib import Path

import imageio
import numpy as np

REPO = Path(__file__).resolve().parents[1]


def load_script(name):
    spec = importlib.util.spec_from_file_location(name, REPO / "scripts" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_render_script_writes_an_mp4_of_the_episode(tmp_path, capsys):
    out = tmp_path / "episode.mp4"
    rc = load_script("render_pong").main(["--out", str(out), "--policy", "random", "--seed", "3"])
    assert rc == 0
    n_written = int(capsys.readouterr().out.split()[1])
    with imageio.get_reader(out, "ffmpeg") as reader:
        frames = [f for f in reader]
    assert len(frames) == n_written > 10  # serve frame plus one per step
    for frame in (frames[0], frames[len(frames) // 2], frames[-1]):
        assert frame.shape == (320, 400, 3)
        assert frame.max() > 150 and (frame.sum(axis=2) > 0).mean() > 0.005


def test_render_script_rejects_missing_policy_file(tmp_path, capsys):
    rc = load_script("render_pong").main(
        ["--out", str(tmp_path / "a.mp4"), "--policy", str(tmp_path / "none.zip")]
    )
    assert rc == 2 and "not found" in capsys.readouterr().err
    assert not (tmp_path / "a.mp4").exists()


def test_render_script_plays_a_saved_policy(tmp_path):
    import torch

    import pong
    from pong.agents import PPOSettings, make_ppo

    torch.set_num_threads(1)
    model = make_ppo(
        pong.make_vec_env(4, seed=0), PPOSettings(n_envs=4, n_steps=32, batch_size=64), seed=0
    )
    model.save(tmp_path / "policy.zip")
    out = tmp_path / "ppo.mp4"
    assert (
        load_script("render_pong").main(
            ["--out", str(out), "--policy", str(tmp_path / "policy.zip")]
        )
        == 0
    )
    with imageio.get_reader(out, "ffmpeg") as reader:
        assert np.asarray(reader.get_data(0)).max() > 150
