"""The paper's detection pipeline with OpenCV, feeding lumped.Tracker frame
by frame as a lab's live loop would (the Python twin of
c_examples/opencv_pipeline.cpp).

For each frame of a sequence with ground truth: render synthetic stereo
images of the tool at its true pose (blue markers, a grey shaft on a
tissue-coloured background), find the markers by HSV thresholding and
contour centroids and the shaft's edges by Canny and HoughLines, step the
tracker with the file's joint readings and these detections, and compare
the tracked end effector with the truth.

    python opencv_pipeline.py SEQUENCE.jsonl OUT_DIR [PARTICLES]

Prints one line per frame, then "converged <mm> <deg>" (median over frames
100-139), the calibration-only error and the time per frame; writes
OUT_DIR/frame_left.png and OUT_DIR/overlay.png (the tracked skeleton).
"""

import pathlib
import sys
import time

import cv2
import numpy as np

import lumped


def project(cam, p):
    """Pixel of camera-frame point p, or None behind the camera."""
    if p[2] < 1e-3:
        return None
    return np.array([cam["fx"] * p[0] / p[2] + cam["cx"], cam["fy"] * p[1] / p[2] + cam["cy"]])


def link_code(link):
    return link if isinstance(link, int) else {"jaw_left": "jaw_left", "jaw_right": "jaw_right"}[link]


def render(cam, camera_from_base, tracker, robot, q):
    """The tool at readings q: the shaft as the hull of two end circles, then
    the markers that face the camera."""
    img = np.zeros((int(cam["height"]), int(cam["width"]), 3), np.uint8)
    img[:] = (70, 60, 150)
    for c in robot.get("cylinders", []):
        m = camera_from_base @ tracker.forward_kinematics(link_code(c["link"]), q)
        hull = []
        for lam in (-0.06, 0.02):  # the shaft's last 8 cm, up to the roll joint's frame
            base = np.array(c["point"]) + lam * np.array(c["direction"])
            for a in np.linspace(0, 2 * np.pi, 48, endpoint=False):
                x = base + c["radius"] * np.array([np.cos(a), np.sin(a), 0.0])
                uv = project(cam, (m @ np.append(x, 1.0))[:3])
                if uv is not None:
                    hull.append(np.round(uv).astype(np.int32))
        if len(hull) >= 3:
            cv2.fillConvexPoly(img, cv2.convexHull(np.array(hull)), (150, 150, 150), cv2.LINE_AA)
    for mk in robot.get("points", []):
        m = camera_from_base @ tracker.forward_kinematics(link_code(mk["link"]), q)
        p = (m @ np.append(mk["position"], 1.0))[:3]
        if mk["link"] == 4:  # a marker on the shaft's far side faces away: hidden
            normal = m[:3, :3] @ np.array([mk["position"][0], mk["position"][1], 0.0])
            if normal @ p > 0:
                continue
        uv = project(cam, p)
        if uv is None:
            continue
        r = max(2, int(round(cam["fx"] * 0.0008 / p[2])))
        cv2.circle(img, tuple(int(v) for v in np.round(uv)), r, (230, 60, 20), cv2.FILLED, cv2.LINE_AA)
    return img


def detect_markers(img):
    """Blue blobs: HSV threshold, contours, centroids; (n, 2) pixels."""
    mask = cv2.inRange(cv2.cvtColor(img, cv2.COLOR_BGR2HSV), (100, 150, 100), (130, 255, 255))
    contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    uv = []
    for c in contours:
        m = cv2.moments(c)
        if m["m00"] >= 2.0 and len(uv) < lumped.MAX_DETECTIONS:
            uv.append((m["m10"] / m["m00"], m["m01"] / m["m00"]))
    return np.array(uv, dtype=np.float64).reshape(-1, 2)


def detect_edges(img):
    """The shaft's straight edges: grey mask, Canny, HoughLines; the four
    strongest lines without near-duplicates; (n, 2) of (rho, theta)."""
    mask = cv2.inRange(cv2.cvtColor(img, cv2.COLOR_BGR2HSV), (0, 0, 100), (180, 40, 200))
    lines = cv2.HoughLines(cv2.Canny(mask, 50, 150), 1, np.pi / 360, 60)
    out = []
    for rho, theta in ([] if lines is None else lines[:, 0, :]):
        dup = any(
            (abs(rho - r) < 8 and abs(theta - t) < 0.08) or (abs(rho + r) < 8 and abs(abs(theta - t) - np.pi) < 0.08)
            for r, t in out
        )
        if not dup:
            out.append((float(rho), float(theta)))
        if len(out) >= 4:
            break
    return np.array(out, dtype=np.float64).reshape(-1, 2)


def main(path, out_dir, particles=None):
    out_dir = pathlib.Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    seq = lumped.read_sequence(path)
    h = seq.header
    robot, cams = h["robot"], h["cameras"]
    tracker = lumped.Tracker(h, mode="lumped", particles=particles, seed=3)
    truth, q_true = seq.truth_camera_from_end_effector, seq.truth_joints
    if np.isnan(truth).any() or np.isnan(q_true).any():
        sys.exit("the pipeline renders from ground truth: this sequence has none")
    tracked, times, last_left = [], [], None
    for i in range(len(seq)):
        # The true camera-from-base: the true end effector and true joints.
        base_true = truth[i] @ np.linalg.inv(tracker.forward_kinematics("end_effector", q_true[i]))
        start = time.perf_counter()
        images = [render(c, np.array(c["camera_from_rig"]) @ base_true, tracker, robot, q_true[i]) for c in cams]
        rendered = time.perf_counter()
        points = [detect_markers(im) for im in images]
        edges = [detect_edges(im) for im in images]
        detected = time.perf_counter()
        f = seq.frame(i)  # the measured readings come from the file, the detections from the images
        d = tracker.step(f["joints"], points=points, edges=edges, t=f["t"])
        times.append((rendered - start, detected - rendered, time.perf_counter() - detected))
        tracked.append(tracker.camera_from_end_effector)
        mm, deg = lumped.pose_error(truth[i], tracked[-1])
        print(f"{i} markers {len(points[0])}/{len(points[-1])} lines {len(edges[0])}/{len(edges[-1])} "
              f"associated {d.points_associated}+{d.edges_associated} error {mm:.3f} mm {deg:.3f} deg")
        last_left = images[0]
    overlay = last_left.copy()
    cam = cams[0]
    pts = []
    for link in (4, 5, 6, "jaw_left", "jaw_right"):
        m = np.array(cam["camera_from_rig"]) @ tracker.camera_from_link(link)
        a = project(cam, m[:3, 3])
        if a is None:
            continue
        pts.append(tuple(int(v) for v in np.round(a)))
        if isinstance(link, str):
            b = project(cam, (m @ np.array([0, 0.009, 0, 1.0]))[:3])
            if b is not None:
                cv2.line(overlay, pts[-1], tuple(int(v) for v in np.round(b)), (0, 255, 0), 2, cv2.LINE_AA)
    for a, b in zip(pts[:3], pts[1:4]):
        cv2.line(overlay, a, b, (0, 255, 0), 2, cv2.LINE_AA)
    for p in pts:
        cv2.circle(overlay, p, 3, (0, 255, 255), cv2.FILLED, cv2.LINE_AA)
    cv2.imwrite(str(out_dir / "frame_left.png"), last_left)
    cv2.imwrite(str(out_dir / "overlay.png"), overlay)
    mm, deg = lumped.converged_error(truth, np.array(tracked))
    if "camera_from_base" in h:
        calibration = np.array([h["camera_from_base"] @ tracker.forward_kinematics("end_effector", q) for q in seq.joints])
        print("calibration only %.4f %.4f" % lumped.converged_error(truth, calibration))
    render_ms, detect_ms, step_ms = 1e3 * np.median(np.array(times), axis=0)
    print(f"median time per frame: detection {detect_ms:.2f} ms, step {step_ms:.2f} ms (N = {tracker.particles}), "
          f"rendering {render_ms:.2f} ms")
    print(f"converged {mm:.4f} {deg:.4f}")


if __name__ == "__main__":
    if len(sys.argv) < 3:
        sys.exit(__doc__)
    main(sys.argv[1], sys.argv[2], int(sys.argv[3]) if len(sys.argv) > 3 else None)
