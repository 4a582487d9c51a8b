"""Several tools under one camera: `replay_tools` runs a version 2
sequence as `lumped replay` does, and `step_tools` (frame by frame, as a
live loop feeds it) steps the same trackers to the same estimates."""

import json
import subprocess

import numpy as np
import pytest

import lumped


def tool_seed(seed, k):
    """The replay's seed of tool k (lumped_tools::multi_replay::tool_seed)."""
    return (seed + k * 0x9E3779B97F4A7C15) % 2**64


@pytest.fixture(scope="module")
def two_psm(cli, tmp_path_factory):
    path = tmp_path_factory.mktemp("tools") / "two_psm.jsonl"
    subprocess.run([cli, "simulate", "--scenario", "two-psm-eye-in-hand", "--seed", "2", "--steps", "30", "--out", str(path)], check=True)
    return path


def test_replay_tools_equals_the_cli(cli, two_psm):
    out = subprocess.run(
        [cli, "replay", str(two_psm), "--mode", "lumped-joints", "--particles", "200", "--seed", "3"],
        check=True, capture_output=True, text=True,
    ).stdout
    lines = [json.loads(x) for x in out.splitlines()]
    replays = lumped.replay_tools(two_psm, mode="lumped-joints", particles=200, seed=3)
    assert len(replays) == 2 and len(lines) == 30
    for k, r in enumerate(replays):
        assert np.array_equal(r.lumped, np.array([line["tools"][k]["lumped"] for line in lines])), k


@pytest.mark.parametrize("share", [False, True, "keyword"])
def test_step_tools_equals_replay_tools(two_psm, share):
    """Frame by frame, with share_shake after each step (or step_tools'
    share_shake=True) when the replay shares the camera's shake: the
    replay's Lumped Errors bit for bit."""
    text = two_psm.read_text().splitlines()
    header, frames = json.loads(text[0]), [json.loads(x) for x in text[1:]]
    trackers = []
    for k, tool in enumerate(header["tools"]):
        view = {"format": "lumped-sequence", "version": 1, "robot": tool["robot"], "n_b": tool["n_b"], "cameras": header["cameras"]}
        for key in ["camera_from_base", "camera_base_from_base", "filter"]:
            if key in tool:
                view[key] = tool[key]
        if "camera_arm" in header:
            view["camera_arm"] = header["camera_arm"]
        trackers.append(lumped.Tracker(view, mode="lumped-joints", particles=200, seed=tool_seed(3, k)))
    want = lumped.replay_tools(two_psm, mode="lumped-joints", particles=200, seed=3, share_shake=bool(share))
    for i, f in enumerate(frames):
        own = [{"joints": np.array(t["joints"]), "camera_joints": np.array(f["camera_joints"]), "t": f["t"]} for t in f["tools"]]
        points = [np.array(p).reshape(-1, 2) for p in f["points"]]
        edges = [np.array(e).reshape(-1, 2) for e in f["edges"]]
        diags = lumped.step_tools(trackers, own, points=points, edges=edges, share_shake=share == "keyword")
        assert len(diags) == 2
        if share == "keyword":
            assert lumped.share_shake(trackers) == [False, False], "shared by the step already"
        elif share:
            assert lumped.share_shake(trackers) == [True, True], i
            assert lumped.share_shake(trackers) == [False, False], "once a frame"
        for k, t in enumerate(trackers):
            assert np.array_equal(t.lumped_vector, want[k].lumped[i]), (i, k)
    with pytest.raises(lumped.InputError):
        lumped.step_tools([trackers[0], trackers[0]], [own[0], own[0]])
    with pytest.raises(lumped.InputError):
        lumped.share_shake([trackers[0], trackers[0]])
    with pytest.raises(lumped.InputError):
        lumped.step_tools(trackers, own[:1])
