"""Random garbage through every argument of Tracker.step: the interpreter
survives, each call either steps or raises a LumpedError (a ValueError) or,
for a scalar argument of the wrong Python type, a TypeError, and a refused
call leaves the tracker as it was (it ends where a twin that was shown only
the good frames ends)."""

import random

import numpy as np

import lumped

SEED = 20261217


def garbage(rng, good):
    """A mutation of one argument's good value, or something else entirely."""
    choices = [
        lambda: None,
        lambda: "text",
        lambda: 3,
        lambda: float("nan"),
        lambda: [],
        lambda: [[]],
        lambda: {"a": 1},
        lambda: np.array([object(), None, "x"], dtype=object),
        lambda: np.full(rng.randint(0, 5), np.inf),
        lambda: np.zeros((rng.randint(0, 40), rng.randint(1, 4))),
        lambda: np.array(good, dtype=np.float32) if isinstance(good, np.ndarray) else good,
        lambda: (good * 1e308) if isinstance(good, np.ndarray) else good,
        lambda: [good, good, good] if good is not None else [None],
        lambda: (np.arange(3), np.zeros((3, 2)), np.array([0.5, 2.0, -1.0])),
        lambda: [(np.arange(2), np.zeros((2, 2)))],
        lambda: np.zeros((2, 2, 2)),
        lambda: [np.ones((1, 2)) * 1e9],
        lambda: rng.random(),
    ]
    return rng.choice(choices)()


def test_garbage_never_crashes_or_corrupts(stationary):
    rng = random.Random(SEED)
    def fresh(seed):
        return lumped.Tracker(stationary.header, mode="lumped-joints", particles=50, seed=seed)

    shown, clean = fresh(2), fresh(2)
    refused = stepped = 0
    for i in range(20):
        good = stationary.frame(i)
        for _ in range(100):
            key = rng.choice(["joints", "points", "edges", "keypoints", "camera_joints", "t"])
            args = dict(good)
            args[key] = garbage(rng, good[key])
            try:
                shown.step(**args)
            except (lumped.LumpedError, TypeError):
                refused += 1
                continue
            # It was accepted: a harmless variant (a float32 copy, None for
            # an empty list...). Start both over on the same footing.
            stepped += 1
            shown, clean = fresh(i), fresh(i)
        shown.step(**good)
        clean.step(**good)
    assert refused > 1000 and stepped > 0, (refused, stepped)
    assert np.array_equal(shown.camera_from_end_effector, clean.camera_from_end_effector)
    assert np.array_equal(shown.joint_errors, clean.joint_errors)
