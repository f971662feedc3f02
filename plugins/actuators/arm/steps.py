"""Threaded task steps that drive the arm: interrupting one aborts the arm, so it holds at once.

A :class:`~groundling.trees.threaded.ThreadedStep` calls ``on_cancel`` when
its task is cancelled, times out or the daemon stops while the work still runs,
and ``on_resume`` once no work of that step runs any more. Every actuator
plugin whose step subjects carry the runtime's :class:`~.client.Arm` as
``arm`` (the chess game, the pick-and-place task) wants the same answer:
``arm.abort`` (moves fail at once, the arm is told to hold where it is) and
``arm.resume`` for the next task. :class:`AbortsArm` is that answer, once.
"""

from __future__ import annotations

import typing

__all__ = ["AbortsArm"]


class AbortsArm:
    """Mixin before ``ThreadedStep``: the subject's ``arm`` is aborted on cancel and resumed after."""

    name: str

    def on_cancel(self, subject: typing.Any) -> None:
        """Interrupted mid-step: abort the arm (moves fail at once, camera requests raise, the arm holds)."""
        abort = getattr(getattr(subject, "arm", None), "abort", None)
        if callable(abort):
            abort(f"{self.name} was interrupted")

    def on_resume(self, subject: typing.Any) -> None:
        resume = getattr(getattr(subject, "arm", None), "resume", None)
        if callable(resume):
            resume()
