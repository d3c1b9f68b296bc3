"""How a point of a batch ended: :class:`PointEnd`, and the message its FMUs' co-simulation gives."""

from __future__ import annotations

__all__ = ["PointEnd", "end_message"]


class PointEnd(dict):
    """How one point ended: ``status``, ``message``, ``t_end``, ``steps`` and its loop metrics."""


def end_message(kind: str, t: float, index, x) -> str:
    """The message of a point that ended at ``t`` (``kind``: violated, linked, invalid or plant), with
    its states ``x`` (n rows of one value per point) at array position ``index``."""
    states = ", ".join(f"x{i} = {xi[index]:.9g}" for i, xi in enumerate(x, start=1))
    if kind == "violated":
        return f"controller: bound violated at t = {t:.9g} s ({states}); step discarded"
    if kind == "linked":
        return f"stopped at t = {t:.9g} s: a point linked to this one failed"
    if kind == "invalid":
        return f"controller: control command v became non-finite at t = {t:.9g} s ({states}); step discarded"
    return f"plant: state became non-finite or an input gain was lost over the step from t = {t:.9g} s; step discarded"
