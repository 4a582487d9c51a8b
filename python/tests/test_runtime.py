"""The binding as a host program uses it: the GIL is released during a
step, a forked child steps with threads, memory stays flat over 10,000
steps, help() has the docs."""

import threading
import time

import numpy as np

import lumped


def test_a_second_thread_runs_during_a_step(stationary):
    """A counting thread records times; with the GIL held through a step it
    could record none strictly inside the step (it executes no bytecode)."""
    tracker = lumped.Tracker(stationary.header, mode="lumped-joints", particles=20000, seed=1)
    stamps, stop = [], threading.Event()

    def count():
        while not stop.is_set():
            stamps.append(time.perf_counter())

    th = threading.Thread(target=count)
    th.start()
    try:
        time.sleep(0.01)
        inside = []
        for i in range(3):
            start = time.perf_counter()
            tracker.step(**stationary.frame(i))
            end = time.perf_counter()
            # Margins for the interpreter's switch interval around the call.
            lo, hi = start + 0.01, end - 0.01
            inside.append(sum(lo < s < hi for s in stamps))
    finally:
        stop.set()
        th.join()
    assert max(inside) > 0, inside


def test_a_tracker_used_from_two_threads_raises_instead_of_racing(stationary):
    """The documented misuse: a second thread touching a tracker during a
    step gets a RuntimeError; the step finishes and the tracker works on."""
    tracker = lumped.Tracker(stationary.header, mode="lumped-joints", particles=20000, seed=1)
    th = threading.Thread(target=lambda: [tracker.step(**stationary.frame(i)) for i in range(3)])
    th.start()
    refused = 0
    while th.is_alive():
        try:
            tracker.camera_from_end_effector
        except RuntimeError:
            refused += 1
        time.sleep(0.001)
    th.join()
    assert refused > 0
    tracker.step(**stationary.frame(3))
    assert tracker.camera_from_end_effector is not None


def test_a_forked_child_steps_with_threads(stationary):
    """With threads > 1 the steps run on a pool of worker threads kept for
    the process; a child of fork (multiprocessing's default on Linux) has
    none of them and must make its own instead of waiting for ever."""
    import os
    tracker = lumped.Tracker(stationary.header, mode="lumped-joints", particles=2000, seed=1, threads=2)
    tracker.step(**stationary.frame(0))  # the parent's pool exists now
    pid = os.fork()
    if pid == 0:
        code = 1
        try:
            tracker.step(**stationary.frame(1))
            twin = lumped.Tracker(stationary.header, mode="lumped-joints", particles=2000, seed=1, threads=2)
            twin.step(**stationary.frame(0))
            code = 0 if tracker.camera_from_end_effector is not None else 1
        finally:
            os._exit(code)
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        done, status = os.waitpid(pid, os.WNOHANG)
        if done:
            break
        time.sleep(0.05)
    else:
        os.kill(pid, 9)
        os.waitpid(pid, 0)
        raise AssertionError("the forked child's step did not finish in 60 s")
    assert os.waitstatus_to_exitcode(status) == 0
    # The parent's pool still works.
    tracker.step(**stationary.frame(1))


def rss_kib():
    with open("/proc/self/statm") as f:
        pages = int(f.read().split()[1])
    import resource
    return pages * resource.getpagesize() // 1024


def test_memory_is_stable_over_10000_steps():
    """Every call the loop of a lab makes, 10,000 times (a short simulated
    sequence replayed over and over with increasing times): the resident
    size after the first 2,000 steps does not grow over the next 8,000."""
    seq = lumped.simulate("stationary", seed=3, steps=50)
    frames = [seq.frame(i) for i in range(len(seq))]
    tracker = lumped.Tracker(seq.header, mode="lumped-joints", particles=20, seed=1)
    period = 1.0 / 30.0

    def run(first, count):
        for k in range(first, first + count):
            f = dict(frames[k % len(frames)], t=k * period)
            tracker.step(**f)
            tracker.camera_from_end_effector, tracker.lumped_vector, tracker.joint_errors
            tracker.camera_from_link(5)
            try:
                tracker.step(**dict(f, joints=f["joints"][:-1]))
            except lumped.FrameRefused:
                pass

    run(0, 2000)
    before = rss_kib()
    run(2000, 8000)
    grown = rss_kib() - before
    assert grown < 1024, f"{grown} KiB more after 8,000 more steps"


def test_help_shows_the_docs():
    assert "Lumped Error" in lumped.Tracker.__doc__
    assert "FrameRefused" in lumped.Tracker.step.__doc__
    assert "lumped replay" in lumped.replay.__doc__
    assert "ValueError" in lumped.LumpedError.__doc__
    assert issubclass(lumped.FrameRefused, lumped.LumpedError) and issubclass(lumped.LumpedError, ValueError)
