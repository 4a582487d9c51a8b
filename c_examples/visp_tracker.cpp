// ViSP and lumped: the scene is described with ViSP types (intrinsics as
// vpCameraParameters, the stereo pair and the base-to-camera calibration as
// vpHomogeneousMatrix), handed to the tracker, and the corrected pose comes
// back as a vpHomogeneousMatrix for ViSP's visual servoing to use.
//
//   visp_tracker ROBOT.json SEQUENCE.jsonl [PARTICLES]
//
// ROBOT.json is a FORMATS.md robot description (DH rows and features); the
// sequence supplies the frames (readings and detections) and, here, the
// calibration values a ViSP application would load from its own files.
// Prints "converged <mm> <deg>" (median over frames 100-139) against truth.
#include "lumped.hpp"

#include <visp3/core/vpCameraParameters.h>
#include <visp3/core/vpHomogeneousMatrix.h>
#include <visp3/core/vpMeterPixelConversion.h>
#include <visp3/core/vpThetaUVector.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <vector>

namespace {

vpHomogeneousMatrix to_visp(const lumped::Pose& p) {
    vpHomogeneousMatrix m;
    for (unsigned i = 0; i < 4; ++i)
        for (unsigned j = 0; j < 4; ++j) m[i][j] = p[4 * i + j];
    return m;
}

std::array<double, 16> from_visp(const vpHomogeneousMatrix& m) {
    std::array<double, 16> p{};
    for (unsigned i = 0; i < 4; ++i)
        for (unsigned j = 0; j < 4; ++j) p[4 * i + j] = m[i][j];
    return p;
}

double median(std::vector<double> v) {
    std::sort(v.begin(), v.end());
    const size_t n = v.size();
    return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

}  // namespace

int main(int argc, char** argv) {
    if (argc < 3) {
        std::fprintf(stderr, "usage: %s ROBOT.json SEQUENCE.jsonl [PARTICLES]\n", argv[0]);
        return 2;
    }
    try {
        std::ifstream robot_file(argv[1]);
        std::stringstream robot_json;
        robot_json << robot_file.rdbuf();
        if (!robot_file) throw std::runtime_error(std::string("cannot read ") + argv[1]);
        lumped::Sequence seq(argv[2]);

        // What a ViSP application holds: intrinsics and poses in ViSP types.
        std::vector<vpCameraParameters> intrinsics;
        std::vector<vpHomogeneousMatrix> camera_from_rig;
        std::vector<std::pair<double, double>> image_size;
        for (const LumpedCamera& c : seq.cameras()) {
            vpCameraParameters cam;
            cam.initPersProjWithoutDistortion(c.fx, c.fy, c.cx, c.cy);
            intrinsics.push_back(cam);
            lumped::Pose rig{};
            std::copy(std::begin(c.camera_from_rig), std::end(c.camera_from_rig), rig.begin());
            camera_from_rig.push_back(to_visp(rig));
            image_size.emplace_back(c.width, c.height);
        }
        const vpHomogeneousMatrix cMb = to_visp(seq.camera_from_base());

        // ... handed to lumped.
        std::vector<LumpedCamera> cameras;
        for (size_t i = 0; i < intrinsics.size(); ++i) {
            LumpedCamera c{};
            c.width = image_size[i].first;
            c.height = image_size[i].second;
            c.fx = intrinsics[i].get_px();
            c.fy = intrinsics[i].get_py();
            c.cx = intrinsics[i].get_u0();
            c.cy = intrinsics[i].get_v0();
            const auto rig = from_visp(camera_from_rig[i]);
            std::copy(rig.begin(), rig.end(), c.camera_from_rig);
            cameras.push_back(c);
        }
        const auto calibration = from_visp(cMb);
        LumpedSetup setup{};
        setup.cameras = cameras.data();
        setup.camera_count = cameras.size();
        setup.n_b = 4;  // the PSM's first four joints are out of view
        setup.camera_from_base = calibration.data();
        LumpedConfig config = lumped::default_config(lumped::Mode::LumpedJoints);
        config.particles = argc > 3 ? static_cast<uint32_t>(std::strtoul(argv[3], nullptr, 10)) : 1000;
        config.seed = 5;
        lumped::Tracker tracker = lumped::Tracker::with_robot_json(robot_json.str(), setup, config);

        std::vector<double> mm, deg;
        vpHomogeneousMatrix cMe;
        for (size_t i = 0; i < seq.size(); ++i) {
            const auto item = seq.at(i);
            tracker.step(item.frame);
            // ... and the corrected pose comes back as ViSP's.
            cMe = to_visp(tracker.camera_from_end_effector());
            if (!item.has_truth || i < 100 || i >= 140) continue;
            const vpHomogeneousMatrix error = to_visp(item.truth).inverse() * cMe;
            mm.push_back(1e3 * error.getTranslationVector().frobeniusNorm());
            deg.push_back(vpMath::deg(vpThetaUVector(error.getRotationMatrix()).getTheta()));
        }
        // The tracked tool tip in the left image, through ViSP's camera model.
        double u = 0, v = 0;
        vpMeterPixelConversion::convertPoint(intrinsics[0], cMe[0][3] / cMe[2][3], cMe[1][3] / cMe[2][3], u, v);
        std::printf("end effector at pixel (%.1f, %.1f), depth %.1f mm\n", u, v, 1e3 * cMe[2][3]);
        if (!mm.empty()) std::printf("converged %.4f %.4f\n", median(mm), median(deg));
    } catch (const std::exception& e) {
        std::fprintf(stderr, "%s\n", e.what());
        return 1;
    }
    return 0;
}
