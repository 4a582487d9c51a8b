"""Replay a sample sequence under the paper's configurations and plot the
tracked end effector's error against the truth, with calibration only for
reference (the reproduction's mean-error figure, for one sequence).

    python replay_plot.py SEQUENCE.jsonl OUT.png [PARTICLES] [SEED]

Prints the converged error (median over frames 100-139) per configuration.
"""

import sys

import matplotlib

matplotlib.use("Agg")  # files only: no display needed
import matplotlib.pyplot as plt
import numpy as np

import lumped


def main(path, out, particles=1000, seed=1):
    seq = lumped.read_sequence(path)
    truth = seq.truth_camera_from_end_effector
    curves = {}
    h = seq.header
    if "camera_from_base" in h:  # stationary camera: calibration only is T^c_b- FK(q~)
        fk = lumped.Tracker(h, particles=1)
        curves["calibration only"] = np.array([h["camera_from_base"] @ fk.forward_kinematics("end_effector", q) for q in seq.joints])
    for mode in lumped.MODES:
        curves[mode] = lumped.replay(seq, mode=mode, particles=particles, seed=seed).camera_from_end_effector
    fig, (ax_mm, ax_deg) = plt.subplots(2, 1, sharex=True, figsize=(7, 6))
    for name, poses in curves.items():
        mm, deg = lumped.pose_error(truth, poses)
        ax_mm.plot(seq.t, mm, label=name)
        ax_deg.plot(seq.t, deg, label=name)
        print("%-17s converged %.3f mm %.3f deg" % ((name,) + lumped.converged_error(truth, poses)))
    ax_mm.set_ylabel("position error (mm)")
    ax_deg.set_ylabel("orientation error (deg)")
    ax_deg.set_xlabel("time (s)")
    for ax in (ax_mm, ax_deg):
        ax.set_yscale("log")
        ax.grid(True, which="both", alpha=0.3)
    ax_mm.legend()
    ax_mm.set_title(f"{path.rsplit('/', 1)[-1]}: N = {particles}, seed {seed}")
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    print(f"wrote {out}")


if __name__ == "__main__":
    if len(sys.argv) < 3:
        sys.exit(__doc__)
    args = sys.argv[1:]
    main(args[0], args[1], *(int(a) for a in args[2:4]))
