"""A child process that draws a run's figures: matplotlib is imported while the run goes on.

``pptc run`` starts one :class:`DrawingChild` when the run starts. The child ignores SIGINT from
its first line, imports matplotlib and draws a throw-away figure into memory (the fonts, the
mathtext parser and the PNG writer load then: about half a second, on the core the run leaves
free), and waits for the columns on its stdin. :meth:`DrawingChild.draw` sends them; the child
draws with :func:`pptc.figures.run_figures.write_figures` - the same bytes as in this process -
and, given two cores, forks once so that two processes draw half the figures each, without a
second import. Anything wrong with the child (it cannot start, dies, answers nothing within
:data:`DRAW_TIMEOUT_S` or garbage) and the figures are drawn in this process instead; an error
that :func:`write_figures` raises in the child is raised here.
"""

from __future__ import annotations

import os
import pickle
import signal
import subprocess
import sys
from pathlib import Path

from .run_figures import FIGURES, write_figures

__all__ = ["DrawingChild", "drawing_processes", "DRAW_TIMEOUT_S", "serve"]

DRAW_TIMEOUT_S = 120.0
"""How long :meth:`DrawingChild.draw` waits for the figures before it kills the child and draws here."""

_PROGRAM = ("import signal; signal.signal(signal.SIGINT, signal.SIG_IGN); "
            "from pptc.figures.drawing_child import serve; serve(); import os; os._exit(0)")
# the child's program: SIGINT ignored before anything is imported; once its answer is flushed, it
# ends without the interpreter's teardown (slow with matplotlib loaded; docs/performance.md)


def drawing_processes() -> int:
    """How many processes draw: 2 when this process may use two cores or more, else 1."""
    try:
        cores = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        cores = os.cpu_count() or 1
    return 2 if cores >= 2 else 1


def _write_order(analysis):
    """A sort key putting figure files in the order :func:`write_figures` writes them."""
    many = len(analysis) > 1
    keys: dict[str, tuple[int, int]] = {}
    for i, loop in enumerate(analysis):
        for j, name in enumerate(f for f in FIGURES if f != "errors_compared"):
            keys.setdefault(f"{name}_{loop.label}" if many else name, (i, j))
    keys.setdefault("errors_compared", (len(analysis), 0))
    return lambda name: keys.get(Path(name).stem, (len(analysis) + 1, 0))


def _answer(out: bytes):
    """The child's answer: ``("ok", names)``, ``("error", exception)``, or None when it is not one."""
    try:
        answer = pickle.loads(out)
    except Exception:  # noqa: BLE001 - nothing, or garbage
        return None
    if isinstance(answer, tuple) and len(answer) == 2 and answer[0] == "ok" and isinstance(answer[1], list) \
            and all(isinstance(name, str) for name in answer[1]):
        return answer
    if isinstance(answer, tuple) and len(answer) == 3 and answer[0] == "error" and isinstance(answer[2], str):
        try:
            exc = pickle.loads(answer[1])
        except Exception:  # noqa: BLE001 - an exception that does not travel: its text does
            exc = None
        return "error", exc if isinstance(exc, Exception) else RuntimeError(answer[2])
    return None


class DrawingChild:
    """The child process; one :meth:`draw` (later ones, and one after :meth:`close`, draw here)."""

    def __init__(self) -> None:
        self._proc = None
        try:
            root = str(Path(__file__).resolve().parent.parent.parent)     # where this pptc is imported from
            env = {**os.environ, "PYTHONPATH": os.pathsep.join([root] + [p for p in [os.environ.get("PYTHONPATH")]
                                                                        if p])}
            self._proc = subprocess.Popen([sys.executable, "-P", "-c", _PROGRAM], stdin=subprocess.PIPE,
                                          stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, env=env,
                                          start_new_session=True)
        except OSError:
            self._proc = None

    @property
    def pid(self) -> int | None:
        """The child's process id (it leads a process group of its own), or None."""
        return None if self._proc is None else self._proc.pid

    @property
    def running(self) -> bool:
        """Whether the child is there, waiting to draw."""
        return self._proc is not None and self._proc.poll() is None

    def draw(self, out_dir, columns: dict, analysis, violation_time=None, units=None, fmt="png",
             only=None) -> list[Path]:
        """:func:`write_figures` in the child (in this process if the child fails).

        Parameters are those of :func:`write_figures`; ``analysis`` may be any loops with ``label``
        and ``signals`` (the child gets those two only).

        Returns
        -------
        list of pathlib.Path
            The files written, in the order :func:`write_figures` returns them.

        Raises
        ------
        Exception
            What :func:`write_figures` raised in the child (the same exception when it can be
            pickled, else a :class:`RuntimeError` with its type and message).
        """
        names = [name for name in FIGURES if only is None or name in only]
        message = pickle.dumps((str(out_dir), columns, [(loop.label, dict(loop.signals), dict(getattr(loop, "limits", None) or {}))
                                                  for loop in analysis],
                                violation_time, units, fmt, names, drawing_processes()),
                               protocol=pickle.HIGHEST_PROTOCOL)
        answer = self._exchange(message)
        if answer is None:
            return write_figures(out_dir, columns, analysis, violation_time, units, fmt, only)
        if answer[0] == "error":
            raise answer[1]
        return [Path(out_dir) / name for name in answer[1]]

    def _exchange(self, message: bytes):
        proc, self._proc = self._proc, None
        if proc is None or proc.poll() is not None:
            self._reap(proc)
            return None
        try:
            out, _ = proc.communicate(message, timeout=DRAW_TIMEOUT_S)
        except BaseException:  # noqa: BLE001 - a timeout, a broken pipe, Ctrl-C: the child goes
            self._reap(proc)
            if sys.exc_info()[0] is KeyboardInterrupt:
                raise
            return None
        return _answer(out)

    def close(self) -> None:
        """End the child without drawing (killed with whatever it started: it has written nothing)."""
        proc, self._proc = self._proc, None
        self._reap(proc)

    @staticmethod
    def _reap(proc) -> None:
        if proc is None:
            return
        try:
            os.killpg(proc.pid, signal.SIGKILL)     # the child and a drawing fork of its own
        except OSError:
            pass
        proc.wait()
        for pipe in (proc.stdin, proc.stdout):
            try:
                pipe.close()
            except (OSError, AttributeError):
                pass


def _warm_up() -> None:
    """Draw a small figure into memory: the first figure of a process pays for loading the fonts,
    the mathtext parser and the PNG writer, here while the run goes on."""
    import io

    from . import mpl
    from .run_figures import legend_above

    fig, ax = mpl.subplots(figsize=(2, 2))
    ax.plot([0.0, 1.0], [0.0, 1.0], "r--", lw=1.0, label="$y_r$")
    ax.set(xlabel="time (s)", ylabel="aleph $\\|\\hat\\theta_1\\|$ $\\aleph$")
    ax.set_title("warm-up", loc="left")
    legend_above(ax)
    fig.subplots_adjust(left=0.13, right=0.97, top=0.91, bottom=0.12, hspace=0.12)
    fig.savefig(io.BytesIO(), format="png", dpi=110)


def _draw_share(job, share: list) -> tuple:
    """``("ok", file names)`` of the figures ``share``, or ``("error", pickled exception, its text)``."""
    from types import SimpleNamespace

    out_dir, columns, loops, violation_time, units, fmt = job
    analysis = [SimpleNamespace(label=label, signals=signals, limits=limits) for label, signals, limits in loops]
    try:
        return "ok", [p.name for p in write_figures(Path(out_dir), columns, analysis, violation_time, units, fmt,
                                                    share)]
    except Exception as exc:  # noqa: BLE001 - reported to the parent as the in-process call would raise it
        try:
            blob = pickle.dumps(exc)
        except Exception:  # noqa: BLE001
            blob = None
        return "error", blob, f"{type(exc).__name__}: {exc}"


def _forked(job, share: list):
    """Draw ``share`` in a fork of this process; returns (pid, the read end of its answer)."""
    read, write = os.pipe()
    pid = os.fork()
    if pid == 0:                                    # the fork: draw, answer, leave without any teardown
        os.close(read)
        with os.fdopen(write, "wb") as out:
            out.write(pickle.dumps(_draw_share(job, share)))
        os._exit(0)
    os.close(write)
    return pid, read


def _collected(pid: int, read: int) -> tuple:
    with os.fdopen(read, "rb") as answer:
        data = answer.read()
    os.waitpid(pid, 0)
    try:
        return pickle.loads(data)
    except Exception:  # noqa: BLE001 - the fork died before answering
        return "error", None, "a drawing process ended without answering"


def serve() -> None:
    """The child's side of :class:`DrawingChild` (started with SIGINT ignored)."""
    from types import SimpleNamespace

    import matplotlib.backends.backend_agg  # noqa: F401 - imported now, while the run goes on
    import matplotlib.figure  # noqa: F401

    try:
        _warm_up()
    except Exception:  # noqa: BLE001 - only a head start
        pass
    try:
        message = pickle.load(sys.stdin.buffer)
    except (EOFError, pickle.UnpicklingError):      # the parent went away, or drew elsewhere
        return
    out_dir, columns, loops, violation_time, units, fmt, names, processes = message
    job = (out_dir, columns, loops, violation_time, units, fmt)
    shares = [share for share in (names[i::processes] for i in range(max(1, processes))) if share] or [[]]
    forks = [_forked(job, share) for share in shares[1:]]
    answers = [_draw_share(job, shares[0])] + [_collected(pid, read) for pid, read in forks]
    failed = [a for a in answers if a[0] != "ok"]
    if failed:
        result = failed[0]
    else:
        order = _write_order([SimpleNamespace(label=loop[0]) for loop in loops])
        result = "ok", sorted((name for a in answers for name in a[1]), key=order)
    sys.stdout.buffer.write(pickle.dumps(result))
    sys.stdout.buffer.flush()
