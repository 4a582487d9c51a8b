"""Every class of bad input the C ABI's misuse checks refuse, from Python:
each raises a ValueError subclass with a message that names the cause, and
none changes the tracker: a tracker that was shown every bad frame below
ends bit for bit where one that never saw them ends.

C statuses with no Python counterpart: NULL, misaligned and dangling
pointers, a second free, caller memory and too-small output buffers
(Python objects own their memory and the binding allocates every output).
A Python `None` where an array is required is refused as an InputError."""

import copy
import json

import numpy as np
import pytest

import lumped
from conftest import sequence_path


def frame(seq, i, **change):
    f = seq.frame(i)
    f.update(change)
    return f


def bad_frames(seq):
    """(name, step keyword arguments, expected exception, expected reason) for frame 5."""
    f = seq.frame(5)
    q = f["joints"]
    nan_q = q.copy(); nan_q[1] = np.nan
    inf_points = [p.copy() for p in f["points"]]; inf_points[0][0, 0] = np.inf
    too_many = [np.full((lumped.MAX_DETECTIONS + 1, 2), 100.0)]
    conf = [(np.array([0]), np.array([[10.0, 10.0]]), np.array([1.5]))]
    return [
        ("wrong reading count", dict(f, joints=q[:-1]), lumped.FrameRefused, "WrongReadingCount"),
        ("camera readings on a stationary rig", dict(f, camera_joints=[0.1]), lumped.FrameRefused, "WrongCameraReadingCount"),
        ("NaN reading", dict(f, joints=nan_q), lumped.FrameRefused, "NotFinite"),
        ("infinite detection", dict(f, points=inf_points), lumped.FrameRefused, "NotFinite"),
        ("too many detections", dict(f, points=too_many), lumped.FrameRefused, "TooManyDetections"),
        ("confidence above 1", dict(f, keypoints=conf), lumped.FrameRefused, "InvalidConfidence"),
        ("time going back", dict(f, t=f["t"] - 1.0), lumped.FrameRefused, "TimeNotIncreasing"),
        ("NaN time", dict(f, t=float("nan")), lumped.FrameRefused, "TimeNotIncreasing"),
        ("more lists than cameras", dict(f, points=f["points"] * 2), lumped.InputError, None),
        ("points of 3 numbers", dict(f, points=[np.zeros((4, 3))]), lumped.InputError, None),
        ("strings as readings", dict(f, joints=["a"] * len(q)), lumped.InputError, None),
        ("None as readings", dict(f, joints=None), lumped.InputError, None),
        ("keypoints without pixels", dict(f, keypoints=[(np.array([1]),)]), lumped.InputError, None),
        ("keypoint id not whole", dict(f, keypoints=[(np.array([1.5]), np.array([[1.0, 2.0]]))]), lumped.InputError, None),
        ("ids and pixels differ in number", dict(f, keypoints=[(np.array([1, 2]), np.array([[1.0, 2.0]]))]), lumped.InputError, None),
    ]


def test_refused_frames_raise_and_leave_the_tracker_as_it_was(stationary):
    clean = lumped.Tracker(stationary.header, mode="lumped-joints", particles=200, seed=4)
    shown = lumped.Tracker(stationary.header, mode="lumped-joints", particles=200, seed=4)
    bad = bad_frames(stationary)
    for i in range(12):
        if i == 6:
            for name, kwargs, exc, reason in bad:
                with pytest.raises(exc) as e:
                    shown.step(**kwargs)
                assert isinstance(e.value, ValueError), name
                assert str(e.value), name
                if reason is not None:
                    assert e.value.reason == reason, (name, str(e.value))
                    assert reason in str(e.value) and str(e.value).startswith("frame refused: "), name
        clean.step(**stationary.frame(i))
        shown.step(**stationary.frame(i))
    assert np.array_equal(clean.camera_from_end_effector, shown.camera_from_end_effector)
    assert np.array_equal(clean.lumped_vector, shown.lumped_vector)
    assert np.array_equal(clean.joint_errors, shown.joint_errors)


def test_readings_outside_the_dvrk_files_limits(stationary, dvrk_share):
    h = stationary.header
    t = lumped.Tracker.from_dvrk(
        dvrk_share / "arm" / "PSM_LARGE_NEEDLE_DRIVER_400006.json",
        features={k: h["robot"][k] for k in ("points", "cylinders")},
        cameras=h["cameras"], camera_from_base=h["camera_from_base"], n_b=h["n_b"],
        mode="lumped-joints", particles=100, seed=1,
    )
    f = stationary.frame(0)
    q = f["joints"].copy()
    q[2] = 115.0  # the insertion in mm instead of m
    with pytest.raises(lumped.FrameRefused) as e:
        t.step(**dict(f, joints=q))
    assert e.value.reason == "OutsideLimits"
    assert t.camera_from_end_effector is None  # nothing accepted yet
    t.step(**f)
    assert t.camera_from_end_effector is not None


def header(seq):
    return copy.deepcopy(seq.header)


def test_bad_headers_and_settings(stationary):
    h = header(stationary)
    cases = []
    not_rigid = header(stationary); not_rigid["camera_from_base"][0][0] = 2.0
    cases.append(("camera_from_base not rigid", lambda: lumped.Tracker(not_rigid), lumped.FormatError, "camera_from_base"))
    bad_nb = header(stationary); bad_nb["n_b"] = 99
    cases.append(("n_b beyond the chain", lambda: lumped.Tracker(bad_nb), lumped.FormatError, "n_b"))
    no_cam = header(stationary); no_cam["cameras"] = []
    cases.append(("no camera", lambda: lumped.Tracker(no_cam), lumped.FormatError, "camera"))
    bad_link = header(stationary); bad_link["robot"]["points"][0]["link"] = "elbow"
    cases.append(("unknown feature link", lambda: lumped.Tracker(bad_link), lumped.FormatError, "elbow"))
    early = header(stationary); early["robot"]["points"][0]["link"] = 1
    cases.append(("feature before n_b", lambda: lumped.Tracker(early), lumped.SetupError, "n_b"))
    cases += [
        ("JSON text that is not JSON", lambda: lumped.Tracker("{not json"), lumped.FormatError, "JSON"),
        ("not a header", lambda: lumped.Tracker({"format": "other"}), lumped.FormatError, "line 1"),
        ("NaN in a header", lambda: lumped.Tracker(dict(h, n_b=float("nan"))), lumped.InputError, "JSON"),
        ("unknown mode", lambda: lumped.Tracker(h, mode="fast"), lumped.InputError, "lumped-joints"),
        ("zero particles", lambda: lumped.Tracker(h, particles=0), lumped.InputError, "particles"),
        ("too many particles", lambda: lumped.Tracker(h, particles=lumped.MAX_PARTICLES + 1), lumped.InputError, "particles"),
        ("zero threads", lambda: lumped.Tracker(h, threads=0), lumped.InputError, "threads"),
        ("unknown setting", lambda: lumped.Tracker(h, point_gama=2.0), lumped.InputError, "point_gama"),
        ("setting out of range", lambda: lumped.Tracker(h, point_gamma=-1.0), lumped.FormatError, "point_gamma"),
        ("setting of the wrong length", lambda: lumped.Tracker(h, joint_walk_std=[0.1]), lumped.FormatError, "joint_walk_std"),
        ("motion walk below 0", lambda: lumped.Tracker(h, joint_motion_walk=-0.05), lumped.FormatError, "joint_motion_walk"),
        ("error spread below 0", lambda: lumped.Tracker(h, joint_error_spread=-0.5), lumped.FormatError, "joint_error_spread"),
        ("Lumped Error motion walk above 1", lambda: lumped.Tracker(h, lumped_motion_walk=1.5), lumped.FormatError, "lumped_motion_walk"),
        ("unknown combination", lambda: lumped.Tracker(h, keypoint_combination="max"), lumped.FormatError, "keypoint_combination"),
        ("missing file", lambda: lumped.read_sequence("/nonexistent.jsonl"), lumped.FormatError, "nonexistent"),
        ("unknown scenario", lambda: lumped.simulate("moon"), lumped.InputError, "stationary"),
        ("zero steps", lambda: lumped.simulate(steps=0), lumped.InputError, "steps"),
    ]
    for name, make, exc, word in cases:
        with pytest.raises(exc) as e:
            make()
        assert isinstance(e.value, ValueError), name
        assert word in str(e.value), (name, str(e.value))


def test_queries_before_the_first_frame_and_bad_links(stationary):
    t = lumped.Tracker(stationary.header, particles=50)
    assert t.camera_from_end_effector is None
    assert t.camera_from_link(5) is None
    with pytest.raises(lumped.InputError):
        t.position_step([0, 0, 0.1], [0, 0, 0], 0.01)
    t.step(**stationary.frame(0))
    for bad in ["elbow", -1, 300, 2.5]:
        with pytest.raises(lumped.InputError):
            t.camera_from_link(bad)
    with pytest.raises(lumped.InputError):
        t.forward_kinematics(4, [0.0] * 3)
    with pytest.raises(lumped.InputError):
        t.position_step([0, 0, np.nan], [0, 0, 0], 0.01)
    with pytest.raises(lumped.InputError):
        t.orientation_target(np.eye(3) * 2)


def test_file_errors_name_the_line(tmp_path):
    lines = sequence_path("psm_stationary_seed1").read_text().splitlines()
    frame = json.loads(lines[3])
    frame["joints"] = frame["joints"][:-1]
    lines[3] = json.dumps(frame)
    p = tmp_path / "short.jsonl"
    p.write_text("\n".join(lines[:6]) + "\n")
    with pytest.raises(lumped.FormatError) as e:
        lumped.read_sequence(p)
    assert "line 4" in str(e.value) and "joints" in str(e.value)


def test_header_text_is_read_as_a_file_is(stationary):
    """A header given as text (or a whole file's text) is read as a file's
    first line is: a byte-order mark, a `\\r\\n` end and blank lines before
    it change nothing; a line over the 4 MiB limit is refused with its
    number; a negative count is refused by Python's own conversion."""
    text = json.dumps(header(stationary))
    plain = lumped.Tracker(text, particles=30, seed=4)
    marked = lumped.Tracker("\ufeff\r\n" + text + "\r\n" + "{not a frame", particles=30, seed=4)
    for t in (plain, marked):
        t.step(**frame(stationary, 0))
    assert plain.lumped_error.tolist() == marked.lumped_error.tolist()
    with pytest.raises(lumped.FormatError) as e:
        lumped.Tracker("x" * ((4 << 20) + 1))
    assert "line 1" in str(e.value) and "longer than" in str(e.value), str(e.value)
    with pytest.raises(OverflowError):
        lumped.Tracker(text, particles=-1)
