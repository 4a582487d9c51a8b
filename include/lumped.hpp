// lumped.hpp: a header-only C++17 wrapper (RAII, exceptions) over lumped.h.
// Hand-written; the C header it wraps is generated.
//
// Ownership: lumped::Tracker and lumped::Sequence own their C handles and
// free them on destruction; they move but do not copy. Every failed call
// throws lumped::Error with the C status and its message. Not thread-safe:
// use one object from one thread at a time. The exception: a
// lumped::Corrector never changes once made, so any number of threads may
// call it at once (its try_* calls do not throw, lock or allocate: for a
// control loop).
#ifndef LUMPED_HPP
#define LUMPED_HPP

#include "lumped.h"

#include <array>
#include <cstddef>
#include <memory>
#include <new>
#include <stdexcept>
#include <string>
#include <vector>

namespace lumped {

/// The thread's message about the call that just failed
/// (`lumped_last_error`: the line and field of a file error, the setting or
/// rule; else the status's own message).
inline std::string last_error(LumpedStatus status) {
    std::string m(256, '\0');
    size_t n = lumped_last_error(&m[0], m.size());
    if (n >= m.size()) {
        m.assign(n + 1, '\0');
        n = lumped_last_error(&m[0], m.size());
    }
    m.resize(n < m.size() ? n : m.size() - 1);
    return m.empty() ? std::string(lumped_status_message(static_cast<int32_t>(status))) : m;
}

/// A failed call: the C status and what went wrong (`last_error`, read
/// when it is thrown, right after the call).
class Error : public std::runtime_error {
public:
    Error(LumpedStatus status, const std::string& what) : std::runtime_error(what + ": " + last_error(status)), status_(status) {}
    LumpedStatus status() const noexcept { return status_; }

private:
    LumpedStatus status_;
};

inline void check(LumpedStatus s, const char* what) {
    if (s != LUMPED_STATUS_OK) throw Error(s, what);
}

/// Row-major 4x4 pose.
using Pose = std::array<double, 16>;

/// The paper's configuration, as the C enum.
enum class Mode : int32_t {
    Lumped = LUMPED_MODE_LUMPED,
    LumpedJoints = LUMPED_MODE_LUMPED_JOINTS,
    AllUnknowns = LUMPED_MODE_ALL_UNKNOWNS,
};

/// Default settings (the paper's da Vinci table, SI units) for a mode.
inline LumpedConfig default_config(Mode mode) {
    LumpedConfig c{};
    check(lumped_config_default(static_cast<int32_t>(mode), &c), "lumped_config_default");
    return c;
}

class Sequence;

/// A heap tracker.
class Tracker {
public:
    Tracker(const LumpedSetup& setup, const LumpedConfig& config) {
        LumpedTracker* t = nullptr;
        check(lumped_tracker_new(&setup, &config, &t), "lumped_tracker_new");
        handle_.reset(t);
    }

    /// From a FORMATS.md sequence header (JSON text); particles 0: the header's.
    static Tracker from_json(const std::string& header, Mode mode, uint32_t particles = 0, uint64_t seed = 0) {
        LumpedTracker* t = nullptr;
        check(lumped_tracker_new_from_json(header.data(), header.size(), static_cast<int32_t>(mode), particles, seed, &t),
              "lumped_tracker_new_from_json");
        return Tracker(t);
    }

    /// A robot from a FORMATS.md robot description (JSON text) with the
    /// cameras and mount of `setup` (its `robot` field is ignored).
    static Tracker with_robot_json(const std::string& robot, const LumpedSetup& setup, const LumpedConfig& config) {
        LumpedTracker* t = nullptr;
        check(lumped_tracker_new_with_robot_json(robot.data(), robot.size(), &setup, &config, &t),
              "lumped_tracker_new_with_robot_json");
        return Tracker(t);
    }

    /// Kinematics from dVRK arm (+ tool) files; features, cameras, mount from `setup`.
    static Tracker with_dvrk_files(const std::string& arm, const std::string* tool, const LumpedSetup& setup,
                                   const LumpedConfig& config) {
        LumpedTracker* t = nullptr;
        check(lumped_tracker_new_with_dvrk_files(arm.c_str(), tool ? tool->c_str() : nullptr, &setup, &config, &t),
              "lumped_tracker_new_with_dvrk_files");
        return Tracker(t);
    }

    /// Forward kinematics of the robot (no correction) in its base frame.
    Pose forward_kinematics(int32_t link, const std::vector<double>& readings) const {
        Pose p{};
        check(lumped_tracker_forward_kinematics(get(), link, readings.data(), readings.size(), p.data()),
              "lumped_tracker_forward_kinematics");
        return p;
    }

    /// The robot's point features and cylinders.
    void features(std::vector<LumpedPointFeature>& points, std::vector<LumpedCylinderFeature>& cylinders) const {
        size_t np = 0, nc = 0;
        LumpedStatus s = lumped_tracker_features(get(), nullptr, 0, &np, nullptr, 0, &nc);
        if (s != LUMPED_STATUS_OK && s != LUMPED_STATUS_BUFFER_TOO_SMALL) check(s, "lumped_tracker_features");
        points.resize(np);
        cylinders.resize(nc);
        check(lumped_tracker_features(get(), points.data(), np, &np, cylinders.data(), nc, &nc), "lumped_tracker_features");
    }

    /// One frame; returns the step's diagnostics.
    LumpedDiagnostics step(const LumpedFrame& frame) {
        LumpedDiagnostics d{};
        check(lumped_tracker_step(get(), &frame, &d), "lumped_tracker_step");
        return d;
    }

    /// What `step_tools` did: per tool its status (`LUMPED_STATUS_OK` or
    /// why its frame was refused, that tracker unchanged) and, where it
    /// stepped, its diagnostics.
    struct ToolsStep {
        std::vector<int32_t> statuses;
        std::vector<LumpedDiagnostics> diagnostics;
    };

    /// Several tools under one camera on one frame (`lumped_tools_step`):
    /// `frames[k]` tool k's readings, time and own detections, `unlabelled[c]`
    /// camera c's points and edges no detector attributed. Throws on wrong
    /// arguments (no tracker stepped); a tool that refuses its frame does
    /// not throw, its status says why.
    static ToolsStep step_tools(const std::vector<Tracker*>& tools, const std::vector<LumpedFrame>& frames,
                                const std::vector<LumpedCameraFrame>& unlabelled) {
        if (frames.size() != tools.size()) throw Error(LUMPED_STATUS_INVALID_LENGTH, "step_tools: one frame per tool");
        std::vector<LumpedTracker*> handles;
        for (Tracker* t : tools) handles.push_back(t ? t->get() : nullptr);
        ToolsStep out{std::vector<int32_t>(tools.size(), -1), std::vector<LumpedDiagnostics>(tools.size())};
        LumpedStatus s = lumped_tools_step(handles.data(), handles.size(), frames.data(), unlabelled.data(), unlabelled.size(),
                                           out.diagnostics.data(), out.statuses.data());
        // Statuses untouched: the arguments were refused before any step.
        if (s != LUMPED_STATUS_OK && (out.statuses.empty() || out.statuses[0] == -1)) check(s, "lumped_tools_step");
        return out;
    }

    /// Camera on an arm, after `step_tools` on a frame
    /// (`lumped_tools_share_shake`): weighs each tool by what the others saw
    /// of the camera's shake; true for each tracker weighed. Pass the tools
    /// whose step status was `LUMPED_STATUS_OK` (one that refused the frame
    /// holds an older frame's shake).
    static std::vector<bool> share_shake(const std::vector<Tracker*>& tools) {
        std::vector<LumpedTracker*> handles;
        for (Tracker* t : tools) handles.push_back(t ? t->get() : nullptr);
        std::vector<int32_t> weighed(tools.size(), 0);
        check(lumped_tools_share_shake(handles.data(), handles.size(), weighed.data()), "lumped_tools_share_shake");
        return std::vector<bool>(weighed.begin(), weighed.end());
    }

    /// `share_shake` among the tools `step` says stepped (status OK), the
    /// others left out (not weighed, `false`): what to call after
    /// `step_tools` when a tool may have refused its frame.
    static std::vector<bool> share_shake(const std::vector<Tracker*>& tools, const ToolsStep& step) {
        if (step.statuses.size() != tools.size()) throw Error(LUMPED_STATUS_INVALID_LENGTH, "share_shake: one status per tool");
        std::vector<Tracker*> stepped;
        for (size_t k = 0; k < tools.size(); ++k)
            if (step.statuses[k] == LUMPED_STATUS_OK) stepped.push_back(tools[k]);
        std::vector<bool> out(tools.size(), false);
        if (stepped.empty()) return out;
        const std::vector<bool> weighed = share_shake(stepped);
        for (size_t k = 0, j = 0; k < tools.size(); ++k)
            if (step.statuses[k] == LUMPED_STATUS_OK) out[k] = weighed[j++];
        return out;
    }

    Pose camera_from_end_effector() const {
        Pose p{};
        check(lumped_tracker_camera_from_end_effector(get(), p.data()), "lumped_tracker_camera_from_end_effector");
        return p;
    }

    Pose camera_from_link(int32_t link) const {
        Pose p{};
        check(lumped_tracker_camera_from_link(get(), link, p.data()), "lumped_tracker_camera_from_link");
        return p;
    }

    /// [wx, wy, wz, bx, by, bz]: axis-angle (rad), translation (m).
    std::array<double, 6> lumped_error() const {
        std::array<double, 6> l{};
        check(lumped_tracker_lumped_error(get(), l.data()), "lumped_tracker_lumped_error");
        return l;
    }

    std::vector<double> joint_errors() const {
        std::vector<double> e(LUMPED_MAX_STATE);
        size_t n = 0;
        check(lumped_tracker_joint_errors(get(), e.data(), e.size(), &n), "lumped_tracker_joint_errors");
        e.resize(n);
        return e;
    }

    bool is_lost() const {
        int32_t lost = 0;
        check(lumped_tracker_is_lost(get(), &lost), "lumped_tracker_is_lost");
        return lost != 0;
    }

    void reinitialize() { check(lumped_tracker_reinitialize(get()), "lumped_tracker_reinitialize"); }

    /// What the estimate corrects, as a plain value to hand to a control
    /// thread after each step (apply it with a lumped::Corrector).
    LumpedCorrection correction() const {
        LumpedCorrection c{};
        check(lumped_tracker_correction(get(), &c), "lumped_tracker_correction");
        return c;
    }

    LumpedTracker* get() const noexcept { return handle_.get(); }

private:
    friend class Sequence;
    explicit Tracker(LumpedTracker* t) : handle_(t) {}
    struct Free {
        void operator()(LumpedTracker* t) const noexcept { lumped_tracker_free(t); }
    };
    std::unique_ptr<LumpedTracker, Free> handle_;
};

/// Corrected poses at the controller's rate: a tracker's kinematics and
/// camera mount, copied once; applies a LumpedCorrection to newer readings
/// on any thread, without touching the tracker.
class Corrector {
public:
    explicit Corrector(const Tracker& tracker)
        : mem_(static_cast<unsigned char*>(::operator new(lumped_corrector_size(), std::align_val_t(lumped_corrector_align())))) {
        check(lumped_corrector_init(tracker.get(), mem_.get(), lumped_corrector_size(), &k_), "lumped_corrector_init");
    }

    /// The end-effector pose in the camera frame for tool readings
    /// `joints[n]` (and camera-arm readings `camera[nc]`; see
    /// LumpedCorrection::camera_joints) under `c`: a status, never an exception.
    LumpedStatus try_camera_from_end_effector(const LumpedCorrection& c, const double* joints, size_t n, const double* camera,
                                              size_t nc, Pose& out) const noexcept {
        return lumped_corrector_camera_from_end_effector(k_, &c, joints, n, camera, nc, out.data());
    }

    /// As try_camera_from_end_effector, for link `link`.
    LumpedStatus try_camera_from_link(const LumpedCorrection& c, const double* joints, size_t n, const double* camera, size_t nc,
                                      int32_t link, Pose& out) const noexcept {
        return lumped_corrector_camera_from_link(k_, &c, joints, n, camera, nc, link, out.data());
    }

    /// try_camera_from_end_effector, throwing lumped::Error on failure.
    Pose camera_from_end_effector(const LumpedCorrection& c, const std::vector<double>& joints,
                                  const std::vector<double>& camera = {}) const {
        Pose p{};
        check(try_camera_from_end_effector(c, joints.data(), joints.size(), camera.data(), camera.size(), p),
              "lumped_corrector_camera_from_end_effector");
        return p;
    }

    const LumpedCorrector* get() const noexcept { return k_; }

private:
    struct Free {
        void operator()(unsigned char* p) const noexcept { ::operator delete(p, std::align_val_t(lumped_corrector_align())); }
    };
    std::unique_ptr<unsigned char, Free> mem_;
    LumpedCorrector* k_ = nullptr;
};

/// A recorded FORMATS.md sequence.
class Sequence {
public:
    explicit Sequence(const std::string& path) {
        LumpedSequence* s = nullptr;
        check(lumped_sequence_open(path.c_str(), &s), ("lumped_sequence_open " + path).c_str());
        handle_.reset(s);
    }

    size_t size() const {
        size_t n = 0;
        check(lumped_sequence_frame_count(handle_.get(), &n), "lumped_sequence_frame_count");
        return n;
    }

    /// Frame i (valid while this sequence lives), its time, and its truth if any.
    struct Item {
        LumpedFrame frame;
        double time;
        bool has_truth;
        Pose truth;
    };

    Item at(size_t i) const {
        Item it{};
        int32_t has = 0;
        check(lumped_sequence_frame(handle_.get(), i, &it.frame, &it.time, it.truth.data(), &has), "lumped_sequence_frame");
        it.has_truth = has != 0;
        return it;
    }

    std::vector<double> truth_joints(size_t i) const {
        std::vector<double> q(LUMPED_MAX_READINGS);
        size_t n = 0;
        check(lumped_sequence_truth_joints(handle_.get(), i, q.data(), q.size(), &n), "lumped_sequence_truth_joints");
        q.resize(n);
        return q;
    }

    std::vector<LumpedCamera> cameras() const {
        size_t n = 0;
        check(lumped_sequence_camera_count(handle_.get(), &n), "lumped_sequence_camera_count");
        std::vector<LumpedCamera> c(n);
        for (size_t i = 0; i < n; ++i) check(lumped_sequence_camera(handle_.get(), i, &c[i]), "lumped_sequence_camera");
        return c;
    }

    /// The stationary calibration T^c_{b-}.
    Pose camera_from_base() const {
        Pose p{};
        check(lumped_sequence_camera_from_base(handle_.get(), p.data()), "lumped_sequence_camera_from_base");
        return p;
    }

    Tracker tracker(Mode mode, uint32_t particles = 0, uint64_t seed = 0) const {
        LumpedTracker* t = nullptr;
        check(lumped_sequence_new_tracker(handle_.get(), static_cast<int32_t>(mode), particles, seed, &t),
              "lumped_sequence_new_tracker");
        return Tracker(t);
    }

private:
    struct Free {
        void operator()(LumpedSequence* s) const noexcept { lumped_sequence_free(s); }
    };
    std::unique_ptr<LumpedSequence, Free> handle_;
};

}  // namespace lumped

#endif  // LUMPED_HPP
