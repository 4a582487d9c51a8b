"""The constructors and the pose and control calls against independent
constructions: a modified-DH product written here in numpy, the dVRK
fixtures' numbers, the paper's controller equations."""

import numpy as np
import pytest

import lumped


def craig(alpha, a, theta, d):
    """Modified DH (Craig): Rx(alpha) Tx(a) Rz(theta) Tz(d)."""
    ca, sa, ct, st = np.cos(alpha), np.sin(alpha), np.cos(theta), np.sin(theta)
    return np.array([[ct, -st, 0, a], [st * ca, ct * ca, -sa, -d * sa], [st * sa, ct * sa, ca, d * ca], [0, 0, 0, 1.0]])


def chain(rows, q, upto=None):
    m = np.eye(4)
    for r, x in list(zip(rows, q))[:upto]:
        if r["type"] == "prismatic":
            m = m @ craig(r["alpha"], r["a"], r.get("theta", 0.0), r["d"] + r.get("offset", 0.0) + x)
        else:
            m = m @ craig(r["alpha"], r["a"], r.get("theta", 0.0) + r.get("offset", 0.0) + x, r["d"])
    return m


def test_forward_kinematics_is_the_dh_product(stationary):
    robot = stationary.header["robot"]
    t = lumped.Tracker(stationary.header, particles=10)
    q = stationary.truth_joints[70]
    for k in range(len(robot["joints"]) + 1):
        assert np.allclose(t.forward_kinematics(k, q), chain(robot["joints"], q, k), atol=1e-12), k
    ee = chain(robot["joints"], q) @ np.array(robot.get("end_effector", {}).get("offset", np.eye(4)))
    assert np.allclose(t.forward_kinematics("end_effector", q), ee, atol=1e-12)


def test_from_robot_is_the_header_tracker(stationary):
    h = stationary.header
    a = lumped.Tracker(h, mode="lumped-joints", particles=100, seed=9)
    b = lumped.Tracker.from_robot(h["robot"], h["cameras"], n_b=h["n_b"], camera_from_base=np.array(h["camera_from_base"]),
                                  mode="lumped-joints", particles=100, seed=9,
                                  **{k: v for k, v in h.get("filter", {}).items() if k != "particles"})
    for i in range(10):
        a.step(**stationary.frame(i))
        b.step(**stationary.frame(i))
    assert np.array_equal(a.camera_from_end_effector, b.camera_from_end_effector)


def test_settings_reach_the_filter(stationary):
    """A setting given as a keyword changes the run (against the header's)."""
    h = stationary.header
    base = lumped.replay(stationary, mode="lumped", particles=100, seed=2)
    t = lumped.Tracker(h, mode="lumped", particles=100, seed=2, point_gamma=5 * h.get("filter", {}).get("point_gamma", 1.0))
    for i in range(5):
        t.step(**stationary.frame(i))
    assert not np.array_equal(t.camera_from_end_effector, base.camera_from_end_effector[4])


def test_from_dvrk_gets_the_tooltip_frame(stationary, dvrk_share):
    """The current dVRK layout (`tooltip_offset`): the end effector is the
    fixture's numbers by hand (arm cut to 3 rows, tool rows, tooltip)."""
    h = stationary.header
    t = lumped.Tracker.from_dvrk(dvrk_share / "arm" / "PSM_LARGE_NEEDLE_DRIVER_400006.json",
                                 cameras=h["cameras"], camera_from_base=h["camera_from_base"], n_b=h["n_b"],
                                 features={"points": h["robot"]["points"]}, particles=10)
    assert t.skipped_keys == [] and t.reading_count == 7
    H = np.pi / 2
    rows = [dict(type="revolute", alpha=H, a=0, d=0, offset=H), dict(type="revolute", alpha=-H, a=0, d=0, offset=-H),
            dict(type="prismatic", alpha=H, a=0, d=0, offset=-0.4318), dict(type="revolute", alpha=0, a=0, d=0.4162, offset=0),
            dict(type="revolute", alpha=-H, a=0, d=0, offset=-H), dict(type="revolute", alpha=-H, a=0.0091, d=0, offset=-H)]
    tip = np.array([[0, -1, 0, 0], [0, 0, 1, 0.0102], [-1, 0, 0, 0], [0, 0, 0, 1.0]])
    for q in ([0, 0, 0.1, 0, 0, 0, 0.3], [0.1, -0.2, 0.15, 0.3, -0.4, 0.5, 0.6]):
        assert np.allclose(t.forward_kinematics("end_effector", q), chain(rows, q) @ tip, atol=1e-12)


def test_from_dvrk_warns_about_skipped_keys(stationary, dvrk_share, tmp_path):
    import shutil
    share = tmp_path / "share"
    shutil.copytree(dvrk_share, share)
    tool = share / "tool" / "LARGE_NEEDLE_DRIVER_400006.json"
    tool.write_text(tool.read_text().replace('"jaw" : {', '"tooltip_offset_v2": 1, "jaw" : {', 1))
    h = stationary.header
    with pytest.warns(UserWarning, match="tooltip_offset_v2"):
        t = lumped.Tracker.from_dvrk(share / "arm" / "PSM_LARGE_NEEDLE_DRIVER_400006.json", cameras=h["cameras"],
                                     camera_from_base=h["camera_from_base"], n_b=h["n_b"], particles=10)
    assert any("tooltip_offset_v2" in k for k in t.skipped_keys)


def test_control_helpers_follow_the_paper(stationary):
    """eq:position_controller_error: d = (T^c_b- T_L)^-1 p^c_g - b^e, a step of
    at most gamma_s along d; the orientation target (R^c_b- R_L)^-1 R^c_g."""
    t = lumped.Tracker(stationary.header, mode="lumped-joints", particles=100, seed=1)
    for i in range(3):
        t.step(**stationary.frame(i))
    base = t.camera_from_virtual_base
    goal, ee = np.array([0.01, -0.02, 0.12]), np.array([0.0, 0.05, -0.1])
    d = (np.linalg.inv(base) @ np.append(goal, 1.0))[:3] - ee
    for max_step in (1e-3, 10.0):
        target, err = t.position_step(goal, ee, max_step)
        assert err == pytest.approx(np.linalg.norm(d), rel=1e-12)
        assert np.allclose(target, ee + d * min(1.0, max_step / np.linalg.norm(d)), atol=1e-12)
    c, s = np.cos(0.3), np.sin(0.3)
    goal_r = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])
    assert np.allclose(t.orientation_target(goal_r), base[:3, :3].T @ goal_r, atol=1e-12)


def test_reinitialize_with_a_seed_is_a_new_tracker(stationary):
    a = lumped.Tracker(stationary.header, particles=100, seed=5)
    for i in range(4):
        a.step(**stationary.frame(i))
    a.reinitialize(seed=6)
    b = lumped.Tracker(stationary.header, particles=100, seed=6)
    for i in range(4, 8):
        a.step(**stationary.frame(i))
        b.step(**stationary.frame(i))
    assert np.array_equal(a.camera_from_end_effector, b.camera_from_end_effector)
    assert a.seed == 6


def rodrigues(v):
    """[exp(w) | b] of a Lumped Error [w; b]."""
    w, b = np.asarray(v[:3]), np.asarray(v[3:])
    t = np.linalg.norm(w)
    k = w / t if t > 0 else w
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    m = np.eye(4)
    m[:3, :3] = np.eye(3) + np.sin(t) * K + (1 - np.cos(t)) * K @ K
    m[:3, 3] = b
    return m


def test_corrector_applies_a_correction_to_newer_readings(stationary):
    # eq:final_estimation_equation built here with numpy: camera_from_base
    # exp(lumped) FK(q + e), the errors on the readings from n_b on.
    h = stationary.header
    t = lumped.Tracker(h, mode="lumped-joints", particles=200, seed=4)
    k = t.corrector()
    assert not t.correction().started
    for i in range(30):
        t.step(**stationary.frame(i))
    c = t.correction()
    assert c.started and len(c.joint_errors) == len(h["robot"]["joints"]) + 1 - h["n_b"]
    assert len(c.camera_joints) == 0 and k.camera_reading_count == 0
    q = np.asarray(stationary.frame(31)["joints"], dtype=float)
    qe = q.copy()
    qe[h["n_b"]:] += c.joint_errors
    ee = np.array(h["robot"].get("end_effector", {}).get("offset", np.eye(4)))
    want = np.array(h["camera_from_base"]) @ rodrigues(c.lumped) @ chain(h["robot"]["joints"], qe) @ ee
    assert np.allclose(k.camera_from_end_effector(c, q), want, atol=1e-9)
    # The tracker's own pose is the same call at its last frame's readings.
    assert np.allclose(k.camera_from_end_effector(c, stationary.frame(29)["joints"]), t.camera_from_end_effector, atol=1e-12)
    with pytest.raises(lumped.InputError, match="joints"):
        k.camera_from_end_effector(c, q[:-1])
    with pytest.raises(lumped.InputError, match="NaN"):
        k.camera_from_end_effector(c, np.full_like(q, np.nan))
    with pytest.raises(lumped.InputError, match="link"):
        k.camera_from_link(c, q, 1)


def test_corrector_serves_another_thread_while_the_tracker_steps(stationary):
    import threading

    t = lumped.Tracker(stationary.header, mode="lumped-joints", particles=300, seed=2)
    t.step(**stationary.frame(0))
    k, box, stop, poses = t.corrector(), [t.correction()], threading.Event(), []

    def control():
        q = stationary.frame(0)["joints"]
        while not stop.is_set():
            poses.append(k.camera_from_end_effector(box[-1], q))

    th = threading.Thread(target=control)
    th.start()
    for i in range(1, 20):
        t.step(**stationary.frame(i))
        box.append(t.correction())
    stop.set()
    th.join()
    assert len(poses) > 0 and all(np.isfinite(p).all() for p in poses)
