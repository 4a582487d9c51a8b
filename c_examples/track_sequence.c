/* Tracks a recorded FORMATS.md sequence with the C ABI and prints, per
 * frame, the end-effector error against the file's ground truth.
 *
 *   track_sequence SEQUENCE.jsonl [lumped|lumped-joints|all-unknowns] [PARTICLES]
 *
 * The last line is "converged <mm> <deg>": the median errors over frames
 * 100-139 (the paper's convergence window), or over all frames if shorter. */
#include "lumped.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static int check(LumpedStatus s, const char *what) {
    if (s != LUMPED_STATUS_OK) {
        fprintf(stderr, "%s: %s\n", what, lumped_status_message((int32_t)s));
        return 0;
    }
    return 1;
}

/* Position (mm) and orientation (deg) error between two row-major poses. */
static void pose_error(const double a[16], const double b[16], double *mm, double *deg) {
    double dx = a[3] - b[3], dy = a[7] - b[7], dz = a[11] - b[11];
    *mm = 1e3 * sqrt(dx * dx + dy * dy + dz * dz);
    /* trace(R_a R_b^T) = sum_ij a_ij b_ij */
    double tr = 0.0;
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++) tr += a[4 * i + j] * b[4 * i + j];
    double c = 0.5 * (tr - 1.0);
    if (c > 1.0) c = 1.0;
    if (c < -1.0) c = -1.0;
    *deg = acos(c) * 180.0 / 3.14159265358979323846;
}

static int cmp(const void *x, const void *y) {
    double a = *(const double *)x, b = *(const double *)y;
    return (a > b) - (a < b);
}

static double median(double *v, size_t n) {
    qsort(v, n, sizeof *v, cmp);
    return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

int main(int argc, char **argv) {
    if (argc < 2) {
        fprintf(stderr, "usage: %s SEQUENCE.jsonl [lumped|lumped-joints|all-unknowns] [PARTICLES]\n", argv[0]);
        return 2;
    }
    int32_t mode = LUMPED_MODE_LUMPED;
    if (argc > 2 && strcmp(argv[2], "lumped-joints") == 0) mode = LUMPED_MODE_LUMPED_JOINTS;
    if (argc > 2 && strcmp(argv[2], "all-unknowns") == 0) mode = LUMPED_MODE_ALL_UNKNOWNS;
    uint32_t particles = argc > 3 ? (uint32_t)strtoul(argv[3], NULL, 10) : 0;

    printf("lumped %s\n", lumped_version());
    LumpedSequence *seq = NULL;
    if (!check(lumped_sequence_open(argv[1], &seq), argv[1])) return 1;
    LumpedTracker *tracker = NULL;
    if (!check(lumped_sequence_new_tracker(seq, mode, particles, 1, &tracker), "tracker")) {
        lumped_sequence_free(seq);
        return 1;
    }
    size_t n = 0;
    lumped_sequence_frame_count(seq, &n);
    double *mm = calloc(n ? n : 1, sizeof *mm), *deg = calloc(n ? n : 1, sizeof *deg);
    size_t used = 0, first = n >= 140 ? 100 : 0, last = n >= 140 ? 140 : n;
    int ok = mm && deg;
    for (size_t i = 0; ok && i < n; i++) {
        LumpedFrame frame;
        double t = 0.0, truth[16], pose[16];
        int32_t has_truth = 0;
        LumpedDiagnostics d;
        ok = check(lumped_sequence_frame(seq, i, &frame, &t, truth, &has_truth), "frame") &&
             check(lumped_tracker_step(tracker, &frame, &d), "step") &&
             check(lumped_tracker_camera_from_end_effector(tracker, pose), "pose");
        if (!ok) break;
        if (!has_truth) {
            printf("%zu t=%.4f ess=%.1f (no truth)\n", i, t, d.effective_particles);
            continue;
        }
        double e_mm, e_deg;
        pose_error(truth, pose, &e_mm, &e_deg);
        printf("%zu t=%.4f error %.3f mm %.3f deg ess=%.1f points=%u edges=%u\n", i, t, e_mm, e_deg,
               d.effective_particles, d.points_associated, d.edges_associated);
        if (i >= first && i < last) {
            mm[used] = e_mm;
            deg[used] = e_deg;
            used++;
        }
    }
    double lumped[6];
    if (ok && check(lumped_tracker_lumped_error(tracker, lumped), "lumped"))
        printf("lumped error w = [%.5f %.5f %.5f] rad, b = [%.3f %.3f %.3f] mm\n", lumped[0], lumped[1], lumped[2],
               1e3 * lumped[3], 1e3 * lumped[4], 1e3 * lumped[5]);
    if (ok && used) printf("converged %.4f %.4f\n", median(mm, used), median(deg, used));
    free(mm);
    free(deg);
    lumped_tracker_free(tracker);
    lumped_sequence_free(seq);
    return ok ? 0 : 1;
}
