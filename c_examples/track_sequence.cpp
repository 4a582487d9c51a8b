// The C++ wrapper (include/lumped.hpp) on a recorded sequence: tracks it and
// prints the final error against ground truth, "converged <mm> <deg>" as
// the median over frames 100-139. Then the several-tools calls on its first
// frames: two trackers of its tool, every detection given as unlabelled
// (`step_tools`), and the camera's shake shared (`share_shake`, which
// weighs trackers only with the camera on an arm); prints "tools <frames
// stepped> <trackers weighed>".
//
//   track_sequence_cpp SEQUENCE.jsonl [PARTICLES]
#include "lumped.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>

namespace {

double median(std::vector<double> v) {
    std::sort(v.begin(), v.end());
    const size_t n = v.size();
    return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

}  // namespace

int main(int argc, char** argv) {
    if (argc < 2) {
        std::fprintf(stderr, "usage: %s SEQUENCE.jsonl [PARTICLES]\n", argv[0]);
        return 2;
    }
    try {
        lumped::Sequence seq(argv[1]);
        const auto particles = argc > 2 ? static_cast<uint32_t>(std::strtoul(argv[2], nullptr, 10)) : 0u;
        lumped::Tracker tracker = seq.tracker(lumped::Mode::LumpedJoints, particles, 2);
        std::vector<double> mm, deg;
        for (size_t i = 0; i < seq.size(); ++i) {
            const auto item = seq.at(i);
            tracker.step(item.frame);
            const lumped::Pose p = tracker.camera_from_end_effector();
            if (!item.has_truth || i < 100 || i >= 140) continue;
            const lumped::Pose& t = item.truth;
            mm.push_back(1e3 * std::hypot(t[3] - p[3], t[7] - p[7], t[11] - p[11]));
            double tr = 0.0;
            for (int k = 0; k < 3; ++k)
                for (int j = 0; j < 3; ++j) tr += t[4 * k + j] * p[4 * k + j];
            deg.push_back(std::acos(std::clamp(0.5 * (tr - 1.0), -1.0, 1.0)) * 180.0 / M_PI);
        }
        const auto e = tracker.joint_errors();
        std::printf("observable joint errors:");
        for (double x : e) std::printf(" %.5f", x);
        std::printf("\n");
        if (!mm.empty()) std::printf("converged %.4f %.4f\n", median(mm), median(deg));
        // Misuse surfaces as an exception carrying the status.
        try {
            tracker.camera_from_link(-9);
            return 1;
        } catch (const lumped::Error& err) {
            if (err.status() != LUMPED_STATUS_INVALID_ARGUMENT) return 1;
        }
        lumped::Tracker a = seq.tracker(lumped::Mode::Lumped, 200, 5), b = seq.tracker(lumped::Mode::Lumped, 200, 6);
        std::vector<lumped::Tracker*> tools{&a, &b};
        size_t stepped = 0, weighed = 0;
        for (size_t i = 0; i < std::min<size_t>(seq.size(), 20); ++i) {
            const auto item = seq.at(i);
            LumpedFrame own = item.frame;
            own.cameras = nullptr;
            own.camera_count = 0;
            const std::vector<LumpedCameraFrame> unlabelled(item.frame.cameras, item.frame.cameras + item.frame.camera_count);
            const auto r = lumped::Tracker::step_tools(tools, {own, own}, unlabelled);
            if (r.statuses != std::vector<int32_t>{LUMPED_STATUS_OK, LUMPED_STATUS_OK}) return 1;
            ++stepped;
            // Among the tools that stepped (here both).
            for (bool w : lumped::Tracker::share_shake(tools, r)) weighed += w;
            // Once a frame: a second call weighs nothing.
            for (bool w : lumped::Tracker::share_shake(tools)) if (w) return 1;
        }
        std::printf("tools %zu %zu\n", stepped, weighed);
        if (seq.size() > 20) {
            // A frame b refuses (a reading short): b is left out of the sharing.
            const auto item = seq.at(20);
            LumpedFrame own = item.frame, short_one = item.frame;
            own.cameras = short_one.cameras = nullptr;
            own.camera_count = short_one.camera_count = 0;
            short_one.joint_count -= 1;
            const std::vector<LumpedCameraFrame> unlabelled(item.frame.cameras, item.frame.cameras + item.frame.camera_count);
            const auto r = lumped::Tracker::step_tools(tools, {own, short_one}, unlabelled);
            if (r.statuses[0] != LUMPED_STATUS_OK || r.statuses[1] == LUMPED_STATUS_OK) return 1;
            if (lumped::Tracker::share_shake(tools, r)[1]) return 1;
        }
        try {
            lumped::Tracker::step_tools({&a, &a}, {LumpedFrame{}, LumpedFrame{}}, {});
            return 1;
        } catch (const lumped::Error& err) {
            if (err.status() != LUMPED_STATUS_INVALID_ARGUMENT) return 1;
        }
    } catch (const lumped::Error& err) {
        std::fprintf(stderr, "%s\n", err.what());
        return 1;
    }
    return 0;
}
