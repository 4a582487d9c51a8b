"""The binding steps exactly the tracker `lumped replay` runs: same header,
mode, particles and seed give the same estimates, bit for bit, whether the
frames come through Tracker.step (numpy arrays, frame by frame, as a live
loop would feed them) or through lumped.replay."""

import json
import subprocess

import numpy as np
import pytest

import lumped
from conftest import sequence_path

CASES = [
    # (sample, mode, particles, seed): both camera mounts, all three
    # configurations, points + edges and keypoints.
    ("psm_stationary_seed1", "lumped-joints", 300, 1),
    ("psm_eye_in_hand_seed1", "all-unknowns", 200, 2),
    ("baxter_keypoints_seed1", "lumped", 300, 3),
]


def cli_replay(cli, path, mode, particles, seed):
    out = subprocess.run(
        [cli, "replay", str(path), "--mode", mode, "--particles", str(particles), "--seed", str(seed)],
        check=True, capture_output=True, text=True,
    ).stdout
    return [json.loads(line) for line in out.splitlines()]


@pytest.mark.parametrize("stem,mode,particles,seed", CASES)
def test_step_by_step_equals_the_cli(cli, stem, mode, particles, seed):
    path = sequence_path(stem)
    want = cli_replay(cli, path, mode, particles, seed)
    seq = lumped.read_sequence(path)
    tracker = lumped.Tracker(seq.header, mode=mode, particles=particles, seed=seed)
    assert len(want) == len(seq)
    for i, line in enumerate(want):
        d = tracker.step(**seq.frame(i))
        # JSON written with float_roundtrip reads back as the same doubles.
        assert np.array_equal(tracker.camera_from_end_effector, np.array(line["camera_from_end_effector"])), i
        assert np.array_equal(tracker.lumped_vector, np.array(line["lumped"])), i
        assert np.array_equal(tracker.joint_errors, np.array(line["joint_errors"])), i
        assert d.effective_particles == line["effective_particles"], i
        assert (d.updated, tracker.lost) == (line["updated"], line["lost"]), i


@pytest.mark.parametrize("stem,mode,particles,seed", CASES[:2])
def test_replay_function_equals_the_cli(cli, stem, mode, particles, seed):
    path = sequence_path(stem)
    want = cli_replay(cli, path, mode, particles, seed)
    r = lumped.replay(str(path), mode=mode, particles=particles, seed=seed)
    assert r.camera_from_end_effector.shape == (len(want), 4, 4)
    assert np.array_equal(r.camera_from_end_effector, np.array([w["camera_from_end_effector"] for w in want]))
    assert np.array_equal(r.lumped, np.array([w["lumped"] for w in want]))
    assert np.array_equal(r.t, np.array([w["t"] for w in want]))
    assert r.refused == []


def test_sequence_arrays_match_the_file(stationary):
    """The arrays against Python's own JSON reading of the file."""
    lines = [json.loads(l) for l in sequence_path("psm_stationary_seed1").read_text().splitlines() if l.strip()]
    header, frames = lines[0], lines[1:]
    # The header as the loader read it: the file's keys, plus the optional
    # feature lists it left out as empty lists.
    robot = stationary.header["robot"]
    assert {k: v for k, v in robot.items() if k in header["robot"]} == header["robot"]
    assert all(robot[k] == [] for k in robot.keys() - header["robot"].keys())
    assert np.array_equal(stationary.t, [f["t"] for f in frames])
    assert np.array_equal(stationary.joints, [f["joints"] for f in frames])
    assert np.array_equal(stationary.truth_camera_from_end_effector, [f["truth"]["camera_from_end_effector"] for f in frames])
    f = stationary.frame(-1)
    for c, pts in enumerate(frames[-1]["points"]):
        assert np.array_equal(f["points"][c], np.array(pts).reshape(-1, 2))


def test_simulate_writes_what_the_cli_writes(cli):
    want = subprocess.run([cli, "simulate", "--scenario", "eye-in-hand", "--seed", "7", "--steps", "20"],
                          check=True, capture_output=True, text=True).stdout
    seq = lumped.simulate("eye-in-hand", seed=7, steps=20)
    assert seq.to_jsonl() == want
    assert len(seq) == 20 and seq.camera_joints.shape[0] == 20
    assert lumped.Sequence.from_jsonl(want).to_jsonl() == want


def test_tracking_corrects_calibration_error(stationary):
    """Not a bit-identity: the filter does its job from Python. The sample's
    calibration error is 14-22 mm (issue 12's table); the paper's
    converged criterion (median over frames 100-139) stays below 1 mm."""
    r = lumped.replay(stationary, mode="lumped-joints", particles=500, seed=1)
    mm, deg = lumped.converged_error(stationary.truth_camera_from_end_effector, r.camera_from_end_effector)
    assert mm < 1.0 and deg < 2.0, (mm, deg)
