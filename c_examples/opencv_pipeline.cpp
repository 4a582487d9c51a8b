// The paper's detection pipeline with OpenCV, end to end: render synthetic
// stereo frames of the tool from a sequence's ground truth (blue markers, a
// grey shaft on tissue-coloured background), find the markers by HSV
// thresholding and contour centroids and the shaft's edges by Canny and
// HoughLines, track with lumped, and write an overlay of the re-projected
// tool skeleton.
//
//   opencv_pipeline SEQUENCE.jsonl OUT_DIR [PARTICLES]
//
// Prints one line per frame and "converged <mm> <deg>" (median over frames
// 100-139 against truth); writes OUT_DIR/frame_left.png (the last rendered
// left image) and OUT_DIR/overlay.png.
#include "lumped.hpp"

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

namespace {

using Pose = lumped::Pose;

cv::Matx44d mat(const Pose& p) { return cv::Matx44d(p.data()); }

cv::Vec3d apply(const cv::Matx44d& m, const double (&x)[3]) {
    const cv::Vec4d v = m * cv::Vec4d(x[0], x[1], x[2], 1.0);
    return {v[0], v[1], v[2]};
}

bool project(const LumpedCamera& c, const cv::Vec3d& p, cv::Point2d& uv) {
    if (p[2] < 1e-3) return false;
    uv = {c.fx * p[0] / p[2] + c.cx, c.fy * p[1] / p[2] + c.cy};
    return true;
}

struct Scene {
    std::vector<LumpedPointFeature> markers;
    std::vector<LumpedCylinderFeature> shafts;
};

/// Draws the tool at the true pose: shaft as the hull of its two end
/// circles, then the markers that face the camera.
cv::Mat render(const LumpedCamera& cam, const cv::Matx44d& camera_from_base, lumped::Tracker& tracker,
               const Scene& s, const std::vector<double>& q) {
    cv::Mat img(static_cast<int>(cam.height), static_cast<int>(cam.width), CV_8UC3, cv::Scalar(70, 60, 150));
    for (const auto& c : s.shafts) {
        const cv::Matx44d m = camera_from_base * mat(tracker.forward_kinematics(c.link, q));
        std::vector<cv::Point> hull_in;
        for (double lambda : {-0.06, 0.02}) {
            // The shaft's last 8 cm, up to the roll joint's frame (z = 0 of link 4).
            const double base[3] = {c.point[0] + lambda * c.direction[0], c.point[1] + lambda * c.direction[1],
                                    c.point[2] + lambda * c.direction[2]};
            for (int k = 0; k < 48; ++k) {
                const double a = 2 * M_PI * k / 48;
                // Any two unit vectors orthogonal to the axis (z here).
                const double x[3] = {base[0] + c.radius * std::cos(a), base[1] + c.radius * std::sin(a), base[2]};
                cv::Point2d uv;
                if (project(cam, apply(m, x), uv)) hull_in.emplace_back(cvRound(uv.x), cvRound(uv.y));
            }
        }
        if (hull_in.size() >= 3) {
            std::vector<cv::Point> hull;
            cv::convexHull(hull_in, hull);
            cv::fillConvexPoly(img, hull, cv::Scalar(150, 150, 150), cv::LINE_AA);
        }
    }
    for (const auto& mk : s.markers) {
        const cv::Matx44d m = camera_from_base * mat(tracker.forward_kinematics(mk.link, q));
        const cv::Vec3d p = apply(m, mk.position);
        // A marker on the shaft's far side faces away: hidden.
        if (mk.link == 4) {
            const double n[3] = {mk.position[0], mk.position[1], 0.0};
            const cv::Vec3d normal = cv::Matx33d(m(0, 0), m(0, 1), m(0, 2), m(1, 0), m(1, 1), m(1, 2), m(2, 0), m(2, 1), m(2, 2)) *
                                     cv::Vec3d(n[0], n[1], n[2]);
            if (normal.dot(p) > 0) continue;
        }
        cv::Point2d uv;
        if (!project(cam, p, uv)) continue;
        const int r = std::max(2, cvRound(cam.fx * 0.0008 / p[2]));
        cv::circle(img, cv::Point(cvRound(uv.x), cvRound(uv.y)), r, cv::Scalar(230, 60, 20), cv::FILLED, cv::LINE_AA);
    }
    return img;
}

/// Blue blobs: HSV threshold, contours, centroids.
std::vector<double> detect_markers(const cv::Mat& img) {
    cv::Mat hsv, mask;
    cv::cvtColor(img, hsv, cv::COLOR_BGR2HSV);
    cv::inRange(hsv, cv::Scalar(100, 150, 100), cv::Scalar(130, 255, 255), mask);
    std::vector<std::vector<cv::Point>> contours;
    cv::findContours(mask, contours, cv::RETR_EXTERNAL, cv::CHAIN_APPROX_SIMPLE);
    std::vector<double> uv;
    for (const auto& c : contours) {
        const cv::Moments m = cv::moments(c);
        if (m.m00 < 2.0 || uv.size() / 2 >= LUMPED_MAX_DETECTIONS) continue;
        uv.push_back(m.m10 / m.m00);
        uv.push_back(m.m01 / m.m00);
    }
    return uv;
}

/// The shaft's straight edges: grey mask, Canny, HoughLines; the strongest
/// lines, dropping near-duplicates of stronger ones. (rho, theta) as OpenCV gives them.
std::vector<double> detect_edges(const cv::Mat& img) {
    cv::Mat hsv, mask, edges;
    cv::cvtColor(img, hsv, cv::COLOR_BGR2HSV);
    cv::inRange(hsv, cv::Scalar(0, 0, 100), cv::Scalar(180, 40, 200), mask);
    cv::Canny(mask, edges, 50, 150);
    std::vector<cv::Vec2f> lines;
    cv::HoughLines(edges, lines, 1, CV_PI / 360, 60);
    std::vector<double> out;
    for (const auto& l : lines) {
        bool duplicate = false;
        for (size_t k = 0; k < out.size(); k += 2) {
            const double dphi = std::fabs(l[1] - out[k + 1]);
            const bool same = std::fabs(l[0] - out[k]) < 8 && dphi < 0.08;
            const bool flipped = std::fabs(l[0] + out[k]) < 8 && std::fabs(dphi - CV_PI) < 0.08;
            duplicate = duplicate || same || flipped;
        }
        if (!duplicate) {
            out.push_back(l[0]);
            out.push_back(l[1]);
        }
        if (out.size() >= 8) break;
    }
    return out;
}

double median(std::vector<double> v) {
    std::sort(v.begin(), v.end());
    const size_t n = v.size();
    return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

}  // namespace

int main(int argc, char** argv) {
    if (argc < 3) {
        std::fprintf(stderr, "usage: %s SEQUENCE.jsonl OUT_DIR [PARTICLES]\n", argv[0]);
        return 2;
    }
    try {
        lumped::Sequence seq(argv[1]);
        const std::string out_dir = argv[2];
        const auto particles = argc > 3 ? static_cast<uint32_t>(std::strtoul(argv[3], nullptr, 10)) : 0u;
        lumped::Tracker tracker = seq.tracker(lumped::Mode::Lumped, particles, 3);
        Scene scene;
        tracker.features(scene.markers, scene.shafts);
        const std::vector<LumpedCamera> cams = seq.cameras();
        std::vector<double> mm, deg;
        cv::Mat last_left;
        for (size_t i = 0; i < seq.size(); ++i) {
            const auto item = seq.at(i);
            const std::vector<double> q_true = seq.truth_joints(i);
            if (!item.has_truth || q_true.empty()) throw std::runtime_error("the pipeline renders from ground truth");
            // The true camera-from-base: true end effector and true joints.
            const cv::Matx44d base_true =
                mat(item.truth) * mat(tracker.forward_kinematics(LUMPED_LINK_END_EFFECTOR, q_true)).inv();
            std::vector<std::vector<double>> points(cams.size()), edges(cams.size());
            std::vector<LumpedCameraFrame> frames(cams.size());
            for (size_t c = 0; c < cams.size(); ++c) {
                const cv::Matx44d camera_from_base = cv::Matx44d(cams[c].camera_from_rig) * base_true;
                const cv::Mat img = render(cams[c], camera_from_base, tracker, scene, q_true);
                if (c == 0) last_left = img;
                points[c] = detect_markers(img);
                edges[c] = detect_edges(img);
                frames[c] = LumpedCameraFrame{points[c].data(), points[c].size() / 2, edges[c].data(), edges[c].size() / 2, nullptr, 0};
            }
            // The measured readings come from the file; the detections from the images.
            LumpedFrame frame = item.frame;
            frame.cameras = frames.data();
            frame.camera_count = frames.size();
            const LumpedDiagnostics d = tracker.step(frame);
            const Pose p = tracker.camera_from_end_effector();
            const Pose& t = item.truth;
            const double e_mm = 1e3 * std::hypot(t[3] - p[3], t[7] - p[7], t[11] - p[11]);
            double tr = 0;
            for (int a = 0; a < 3; ++a)
                for (int b = 0; b < 3; ++b) tr += t[4 * a + b] * p[4 * a + b];
            const double e_deg = std::acos(std::clamp(0.5 * (tr - 1.0), -1.0, 1.0)) * 180.0 / M_PI;
            std::printf("%zu markers %zu/%zu lines %zu/%zu associated %u+%u error %.3f mm %.3f deg\n", i, points[0].size() / 2,
                        points[1].size() / 2, edges[0].size() / 2, edges[1].size() / 2, d.points_associated, d.edges_associated,
                        e_mm, e_deg);
            if (i >= 100 && i < 140) {
                mm.push_back(e_mm);
                deg.push_back(e_deg);
            }
        }
        // Overlay: the tracked skeleton (link 4, 5, 6 origins, jaws, tip) on the last left image.
        cv::Mat overlay = last_left.clone();
        std::vector<cv::Point> skeleton;
        for (int32_t link : {4, 5, 6, LUMPED_LINK_JAW_LEFT, LUMPED_LINK_JAW_RIGHT}) {
            const cv::Matx44d m = cv::Matx44d(cams[0].camera_from_rig) * mat(tracker.camera_from_link(link));
            const double origin[3] = {0, 0, 0}, tip[3] = {0, 0.009, 0};
            cv::Point2d a, b;
            if (project(cams[0], apply(m, origin), a)) skeleton.emplace_back(cvRound(a.x), cvRound(a.y));
            if (link < 0 && project(cams[0], apply(m, tip), b)) {
                cv::line(overlay, cv::Point(cvRound(a.x), cvRound(a.y)), cv::Point(cvRound(b.x), cvRound(b.y)), cv::Scalar(0, 255, 0), 2, cv::LINE_AA);
            }
        }
        for (size_t k = 1; k < skeleton.size() && k < 4; ++k) cv::line(overlay, skeleton[k - 1], skeleton[k], cv::Scalar(0, 255, 0), 2, cv::LINE_AA);
        for (const auto& pt : skeleton) cv::circle(overlay, pt, 3, cv::Scalar(0, 255, 255), cv::FILLED, cv::LINE_AA);
        if (!cv::imwrite(out_dir + "/frame_left.png", last_left) || !cv::imwrite(out_dir + "/overlay.png", overlay))
            throw std::runtime_error("cannot write images to " + out_dir);
        if (!mm.empty()) std::printf("converged %.4f %.4f\n", median(mm), median(deg));
    } catch (const std::exception& e) {
        std::fprintf(stderr, "%s\n", e.what());
        return 1;
    }
    return 0;
}
