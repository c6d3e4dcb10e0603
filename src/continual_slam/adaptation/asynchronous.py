"""Asynchronous online adaptation (CoVIO-style): odometry at camera rate, updates behind it.

In the synchronous step a frame's pose waits for its update cycles (seconds on a CPU). In the
asynchronous mode the online module answers every frame at once with the odometry learner's
PoseNet as it stands (a :class:`PoseSnapshot`, refreshed after each finished frame of updates),
and hands the frame's triplet to an :class:`UpdateWorker` thread that runs the update cycles
behind the camera (the options: `continual_slam.adaptation.options.AsynchronousOptions`):

- the worker holds one running and at most one pending triplet; a newer triplet replaces the
  pending one, which is then never adapted on (counted as not adapted; the camera does not wait);
- the lag of a pose is the number of used frames between it and the last frame whose updates
  its weights include (always >= 1: a frame's own updates come after its pose). When that would
  exceed `max_lag_frames`, the odometry waits for the worker: the lag is bounded, and measured
  for every frame;
- `realtime` feeds the frames at the pace of their timestamps, as a live camera would (without
  it the frames come as fast as they are read, and the worker adapts on few of them).

Results depend on timing (which triplets are adapted on), so they are not reproducible bit for
bit, unlike the synchronous step; the synchronous step stays the default.
"""

from __future__ import annotations

import copy
import threading
import time
from collections.abc import Callable

import numpy as np
import torch

from continual_slam.networks import PoseNet


class PoseSnapshot:
    """A frozen copy of the odometry PoseNet that the camera thread predicts with.

    The worker `refresh`es it after each frame's updates; the lock keeps a prediction from
    reading weights that are half copied. `frame_number` is the used frame whose updates the
    copy holds last.
    """

    def __init__(self, pose_net: PoseNet, frame_number: int) -> None:
        self.net = copy.deepcopy(pose_net).eval().requires_grad_(False)
        self.frame_number = frame_number
        self._lock = threading.Lock()

    @torch.no_grad()
    def refresh(self, pose_net: PoseNet, frame_number: int) -> None:
        with self._lock:
            for target, source in zip(
                self.net.state_dict().values(), pose_net.state_dict().values(), strict=True
            ):
                target.copy_(source)
            self.frame_number = frame_number

    @torch.no_grad()
    def predict(self, earlier: torch.Tensor, later: torch.Tensor) -> tuple[np.ndarray, int]:
        """(4, 4) T_prev_cur of images (1, 3, H, W), and the frame number of the weights."""
        with self._lock:
            output = self.net(earlier, later)
            frame_number = self.frame_number
        return torch.linalg.inv(output.T_later_earlier[0]).double().cpu().numpy(), frame_number


class UpdateWorker:
    """A thread that runs jobs (one frame's update cycles each) one at a time.

    A newer submitted job replaces the pending one, which never runs. An exception in a job stops
    the worker and is raised again in the submitting thread (at the next `submit`, `wait_for` or
    `drain`).
    """

    def __init__(self) -> None:
        self._condition = threading.Condition()
        self._pending: Callable[[], None] | None = None
        self._running: Callable[[], None] | None = None
        self._error: BaseException | None = None
        self._stopped = False
        self._thread = threading.Thread(target=self._loop, name="cslam-updates", daemon=True)
        self._thread.start()

    def submit(self, job: Callable[[], None]) -> None:
        with self._condition:
            self._raise_error()
            self._pending = job
            self._condition.notify_all()

    def wait_for(self, done: Callable[[], bool]) -> float:
        """Block until `done()` or the worker is idle; returns the seconds waited."""
        started = time.perf_counter()
        with self._condition:
            while not done() and (self._pending is not None or self._running is not None):
                self._raise_error()
                self._condition.wait()
            self._raise_error()
        return time.perf_counter() - started

    def drain(self) -> float:
        """Run what is pending and wait until the worker is idle; returns the seconds waited."""
        return self.wait_for(lambda: False)

    def close(self) -> None:
        """Stop the thread after the running job (pending work is abandoned)."""
        with self._condition:
            self._stopped = True
            self._condition.notify_all()
        self._thread.join()

    def _raise_error(self) -> None:
        if self._error is not None:
            error, self._error = self._error, None
            raise error

    def _loop(self) -> None:
        while True:
            with self._condition:
                while self._pending is None and not self._stopped:
                    self._condition.wait()
                if self._stopped:
                    return
                self._running, self._pending = self._pending, None
            try:
                self._running()
            except BaseException as error:  # handed to the camera thread
                with self._condition:
                    self._error, self._running, self._pending = error, None, None
                    self._stopped = True
                    self._condition.notify_all()
                return
            with self._condition:
                self._running = None
                self._condition.notify_all()
