// A 1 kHz control loop beside the tracker (include/lumped.hpp): a control
// thread ticks every millisecond on simulated joint readings and asks for
// the corrected end-effector pose each tick (lumped::Corrector); a second
// thread steps the tracker whenever an image "arrives" and hands the new
// correction over through a lock-free triple buffer. The control thread
// never touches the tracker.
//
// The readings are a recorded sequence's, interpolated to 1 kHz and played
// forwards and backwards for as long as asked. Frame k is exposed at its own
// time and arrives LATENCY later, carrying the readings at its exposure (the
// step weighs the image against those); the control loop applies each
// correction to the newest readings.
//
//   control_loop SEQUENCE.jsonl [SECONDS=60] [PARTICLES]
//
// Prints the tick times (the buffer read and the pose call) as p50, p99 and
// max; how late each tick woke (the operating system's scheduling, not the
// library: a real-time kernel and a pinned thread bring it down); and at
// the frames' instants (after the first 60 frames) the median position
// error of the pose the loop used against the sequence's truth.
#include "lumped.hpp"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <thread>
#include <vector>

namespace {

using Clock = std::chrono::steady_clock;

// One writer, one reader, no lock: the writer fills its own slot and swaps
// it into the middle; the reader swaps the middle out when it is fresh.
template <typename T>
class TripleBuffer {
public:
    void publish(const T& v) {
        slots_[back_] = v;
        back_ = middle_.exchange(back_ | kFresh, std::memory_order_acq_rel) & kIndex;
    }
    // The newest value published, or the last one read.
    const T& read() {
        if (middle_.load(std::memory_order_relaxed) & kFresh)
            front_ = middle_.exchange(front_, std::memory_order_acq_rel) & kIndex;
        return slots_[front_];
    }

private:
    static constexpr int kFresh = 4, kIndex = 3;
    T slots_[3]{};
    int back_ = 0, front_ = 1;
    std::atomic<int> middle_{2};
};

double percentile(std::vector<double> v, double p) {
    std::sort(v.begin(), v.end());
    return v[std::min(v.size() - 1, static_cast<size_t>(p * (v.size() - 1) + 0.5))];
}

}  // namespace

int main(int argc, char** argv) {
    if (argc < 2) {
        std::fprintf(stderr, "usage: %s SEQUENCE.jsonl [SECONDS=60] [PARTICLES]\n", argv[0]);
        return 2;
    }
    try {
        const double seconds = argc > 2 ? std::atof(argv[2]) : 60.0;
        const auto particles = argc > 3 ? static_cast<uint32_t>(std::strtoul(argv[3], nullptr, 10)) : 0u;
        constexpr double kTick = 1e-3, kLatency = 0.02;
        lumped::Sequence seq(argv[1]);
        const size_t n = seq.size();
        std::vector<lumped::Sequence::Item> frames;
        for (size_t i = 0; i < n; ++i) frames.push_back(seq.at(i));
        if (n < 2) throw std::runtime_error("the sequence needs two frames");
        const double period = frames[1].time - frames[0].time;
        const size_t readings = frames[0].frame.joint_count, camera_readings = frames[0].frame.camera_joint_count;
        // Played forwards and backwards: the k-th frame shown is frames[order(k)].
        auto order = [n](size_t k) {
            const size_t m = k % (2 * n - 2);
            return m < n ? m : 2 * n - 2 - m;
        };
        // Readings at simulated time t: between the frames shown either side.
        auto readings_at = [&](double t, std::vector<double>& q, std::vector<double>& qc) {
            const size_t k = static_cast<size_t>(t / period);
            const double a = t / period - static_cast<double>(k);
            const LumpedFrame &f0 = frames[order(k)].frame, &f1 = frames[order(k + 1)].frame;
            for (size_t j = 0; j < readings; ++j) q[j] = (1 - a) * f0.joints[j] + a * f1.joints[j];
            for (size_t j = 0; j < camera_readings; ++j) qc[j] = (1 - a) * f0.camera_joints[j] + a * f1.camera_joints[j];
        };

        lumped::Tracker tracker = seq.tracker(lumped::Mode::LumpedJoints, particles, 1);
        const lumped::Corrector corrector(tracker);
        TripleBuffer<LumpedCorrection> mailbox;
        mailbox.publish(tracker.correction());
        const auto start = Clock::now() + std::chrono::milliseconds(10);
        auto at = [start](double t) { return start + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(t)); };
        const size_t shown = static_cast<size_t>(seconds / period);
        std::atomic<bool> failed{false};

        // The tracker's thread: frame k arrives at k * period + latency.
        std::thread stepper([&] {
            try {
                for (size_t k = 0; k < shown; ++k) {
                    std::this_thread::sleep_until(at(static_cast<double>(k) * period + kLatency));
                    LumpedFrame f = frames[order(k)].frame;
                    f.has_time = 1;
                    f.time = static_cast<double>(k) * period;
                    tracker.step(f);
                    mailbox.publish(tracker.correction());
                }
            } catch (const lumped::Error& e) {
                std::fprintf(stderr, "step: %s\n", e.what());
                failed = true;
            }
        });

        // The control thread (this one): a tick every millisecond.
        const size_t ticks = static_cast<size_t>(seconds / kTick);
        std::vector<double> tick_us, late_us, error_mm;
        tick_us.reserve(ticks);
        late_us.reserve(ticks);
        std::vector<double> q(readings), qc(camera_readings);
        lumped::Pose pose{};
        for (size_t i = 0; i < ticks && !failed; ++i) {
            const double t = static_cast<double>(i) * kTick;
            std::this_thread::sleep_until(at(t));
            readings_at(t, q, qc);
            const auto t0 = Clock::now();
            const LumpedCorrection& c = mailbox.read();
            // On a camera arm the camera stays where the correction's frame
            // put it (its readings carry white noise; see lumped.h).
            const double* cam = c.camera_count ? c.camera_joints : qc.data();
            const LumpedStatus s = corrector.try_camera_from_end_effector(c, q.data(), q.size(), cam, c.camera_count ? c.camera_count : qc.size(), pose);
            const auto t1 = Clock::now();
            if (s != LUMPED_STATUS_OK) {
                std::fprintf(stderr, "tick %zu: %s\n", i, lumped_status_message(s));
                failed = true;
                break;
            }
            tick_us.push_back(std::chrono::duration<double, std::micro>(t1 - t0).count());
            late_us.push_back(std::chrono::duration<double, std::micro>(t0 - at(t)).count());
            // At a frame's instant the readings are that frame's: compare with its truth.
            const double frames_in = t / period;
            const size_t k = static_cast<size_t>(std::lround(frames_in));
            if (std::fabs(frames_in - static_cast<double>(k)) * period < 0.5 * kTick && k >= 60) {
                const auto& truth = frames[order(k)];
                if (truth.has_truth)
                    error_mm.push_back(1e3 * std::hypot(truth.truth[3] - pose[3], truth.truth[7] - pose[7], truth.truth[11] - pose[11]));
            }
        }
        stepper.join();
        if (failed || tick_us.empty()) return 1;
        std::printf("ticks %zu over %.1f s, frames %zu\n", tick_us.size(), seconds, shown);
        std::printf("tick us p50 %.2f p99 %.2f max %.2f\n", percentile(tick_us, 0.5), percentile(tick_us, 0.99),
                    *std::max_element(tick_us.begin(), tick_us.end()));
        std::printf("wake-up late us p50 %.1f p99 %.1f max %.1f\n", percentile(late_us, 0.5), percentile(late_us, 0.99),
                    *std::max_element(late_us.begin(), late_us.end()));
        if (!error_mm.empty()) std::printf("frame-instant error mm median %.3f\n", percentile(error_mm, 0.5));
    } catch (const std::exception& e) {
        std::fprintf(stderr, "%s\n", e.what());
        return 1;
    }
    return 0;
}
