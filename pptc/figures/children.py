"""The child processes that draw a run's figures while, and after, the run goes on.

:class:`FigureProcesses` draws them in two child processes (:class:`FigureProcess`) started at
the beginning of a run: each imports matplotlib and draws a throw-away figure while the run goes
on (half a second, on the core the run leaves free), then draws its share of the figures
(split by :data:`FIGURE_COST`) from the columns sent to it with the same
:func:`pptc.figures.run_figures.write_figures` (the same bytes). Anything wrong with a child (it
cannot start, dies, answers nothing or garbage) and its figures are drawn in this process instead.
"""

from __future__ import annotations

import contextlib
import itertools
import os
import pickle
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np

from .run_figures import FIGURES, legend_above, write_figures

__all__ = ["FigureProcess", "FigureProcesses", "default_children", "FIGURE_COST", "IMPORT_LOCK_WAIT_S",
           "DRAW_TIMEOUT_S", "serve"]


FIGURE_COST = {"tracking": 0.065, "error_funnel": 0.065, "states": 0.10, "v_aleph": 0.08, "hysteresis_loop": 0.06,
               "theta_norms": 0.07, "errors_compared": 0.075}
"""Seconds to draw each figure of one loop of Example 1 (50,000 rows; states with 3 states) in a
process that has drawn before: the weights by which :class:`FigureProcesses` shares the figures
out. Only their ratios matter."""

_SIGNALS = {"tracking": ("y", "yr"), "error_funnel": ("e1", "band_lower", "band_upper"), "states": ("states",),
            "v_aleph": ("v", "aleph"), "hysteresis_loop": ("v", "aleph"), "theta_norms": ("theta_norms",),
            "errors_compared": ("e1", "band_lower", "band_upper")}
# the analysis keys whose columns each figure reads (besides time)


def _cost(name: str, analysis) -> float:
    """The expected drawing time of figure ``name`` over every loop (0 for a figure no loop draws)."""
    if name == "errors_compared":
        return FIGURE_COST[name] if len(analysis) > 1 else 0.0
    total = 0.0
    for loop in analysis:
        if any(loop.signals.get(key) for key in _SIGNALS[name]):
            total += FIGURE_COST[name] * (len(loop.signals["states"]) / 3 if name == "states" else 1.0)
    return total


def _shares(names: list, analysis, n: int) -> list[list[str]]:
    """``names`` in at most ``n`` non-empty lists of about equal :func:`_cost`, each in the order of ``names``.

    The best split when there are few ways to split (``n ** len(names)`` up to 4096: two children
    and the 7 figures make 128), else the longest first, each to the least loaded list."""
    costs = [_cost(name, analysis) for name in names]
    n = max(1, min(n, len(names)))
    if n ** len(names) <= 4096:
        def load(assign):
            return max(sum(c for c, a in zip(costs, assign) if a == j) for j in range(n))

        assign = min(itertools.product(range(n), repeat=len(names)), key=load)
    else:
        loads, assign = [0.0] * n, [0] * len(names)
        for i in sorted(range(len(names)), key=lambda i: -costs[i]):
            assign[i] = j = loads.index(min(loads))
            loads[j] += costs[i]
    shares = [[name for name, a in zip(names, assign) if a == j] for j in range(n)]
    return [share for share in shares if share]


def _columns_for(names, analysis, columns: dict) -> dict:
    """The columns that the figures ``names`` of :func:`write_figures` read: time and their signals."""
    wanted = {"time"}
    keys = {key for name in names for key in _SIGNALS[name]}
    for loop in analysis:
        for key in keys:
            value = loop.signals.get(key)
            wanted.update(value if isinstance(value, (list, tuple)) else [value])
    return {k: np.ascontiguousarray(v) for k, v in columns.items() if k in wanted}


def _order(analysis):
    """A sort key putting figure files in the order :func:`write_figures` writes them."""
    many = len(analysis) > 1
    keys = {}
    for i, loop in enumerate(analysis):
        for j, name in enumerate(f for f in FIGURES if f != "errors_compared"):
            keys.setdefault(f"{name}_{loop.label}" if many else name, (i, j))
    keys.setdefault("errors_compared", (len(analysis), 0))
    return lambda path: keys.get(Path(path).stem, (len(analysis) + 1, 0))


def _answer(out: bytes):
    """A child's answer: ``("ok", names)``, ``("error", exception)``, or None when it is not one."""
    try:
        answer = pickle.loads(out)
    except Exception:  # noqa: BLE001 - nothing, or garbage
        return None
    if not isinstance(answer, tuple):
        return None
    if len(answer) == 2 and answer[0] == "ok" and isinstance(answer[1], list) \
            and all(isinstance(name, str) for name in answer[1]):
        return answer
    if len(answer) == 3 and answer[0] == "error" and isinstance(answer[2], str):
        try:
            exc = pickle.loads(answer[1])
        except Exception:  # noqa: BLE001 - an exception that does not travel: its text does
            exc = None
        return "error", exc if isinstance(exc, Exception) else RuntimeError(answer[2])
    return None


class FigureProcess:
    """A child process that imports matplotlib now and draws later.

    The child ignores SIGINT from its first line (an interrupted run ends it through ``close``),
    imports matplotlib and draws a small figure into memory (the fonts and the mathtext parser
    are loaded then, not after the run), then waits for the columns on its stdin. ``draw`` sends
    them and waits for the figures; ``close`` ends the child when no figures are wanted. It
    also ends by itself when this process goes away: its stdin closes.

    One draw per child: after ``draw`` or ``close``, ``draw`` draws in this process.
    """

    def __init__(self, optional: bool = False) -> None:
        """``optional``: a helper child, which ends at once if it cannot take the import lock in
        :data:`IMPORT_LOCK_WAIT_S` (a busy machine: :func:`_one_at_a_time`) instead of importing
        anyway; :class:`FigureProcesses` then shares the figures among the children left."""
        self._proc = None
        self._answer = None         # what the child answered to _exchange
        try:
            root = str(Path(__file__).resolve().parent.parent.parent)
            env = {**os.environ, "PYTHONPATH": os.pathsep.join([root] + [p for p in [os.environ.get("PYTHONPATH")] if p])}
            argv = [sys.executable, "-P", "-c", _CHILD] + (["optional"] if optional else [])
            self._proc = subprocess.Popen(argv, stdin=subprocess.PIPE,
                                          stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, env=env)
        except OSError:
            self._proc = None

    def draw(self, out_dir: Path, columns: dict, analysis, violation_time=None, units=None, fmt="png",
             only=None) -> list[Path]:
        """:func:`write_figures` in the child (in this process if the child fails).

        Parameters are those of :func:`write_figures`; ``analysis`` may be any loops with
        ``label`` and ``signals`` (the child gets those two only).

        Returns
        -------
        list of pathlib.Path
            The files written, as :func:`write_figures` returns them.

        Raises
        ------
        Exception
            What :func:`write_figures` raised in the child (the same exception when it can be
            pickled, else a :class:`RuntimeError` with its type and message); the child not
            starting, dying, or answering anything else is no error: the figures are drawn here.
        """
        return _draw([self], out_dir, columns, analysis, violation_time, units, fmt, only)

    def close(self) -> None:
        """End the child without drawing (killed: it has written nothing; waited for: no zombie)."""
        self._kill()

    def _exchange(self, message: bytes) -> None:
        """Send ``message``, wait for the child to end; its answer (or None) in ``_answer``."""
        proc, self._answer = self._proc, None
        if proc is None:
            return
        try:
            out, _ = proc.communicate(message, timeout=DRAW_TIMEOUT_S)
        except Exception:  # noqa: BLE001 - the child is a shortcut only (a timeout included)
            self._kill()
        else:
            self._proc = None
            self._answer = _answer(out)

    def _kill(self) -> None:
        proc, self._proc = self._proc, None
        if proc is not None:
            proc.kill()
            proc.wait()
            for pipe in (proc.stdin, proc.stdout):
                try:
                    pipe.close()
                except OSError:
                    pass


def default_children() -> int:
    """How many drawing children a run starts: 2 when this process may use two cores or more and
    the machine is not already busy (1-minute load average below the cores), else 1.

    Two children halve the figure phase only when a second core is free after the loop; on a busy
    machine (several runs at once) they double the import work for nothing (measured by review:
    six concurrent runs 45 % slower with two children each)."""
    try:
        cores = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        cores = os.cpu_count() or 1
    if cores < 2:
        return 1
    try:
        load = os.getloadavg()[0]
    except (AttributeError, OSError):
        return 2
    return 2 if load < cores else 1


class FigureProcesses:
    """Several :class:`FigureProcess` children, each drawing a share of the figures.

    All start at once and import matplotlib while the run goes on, one after the other
    (:func:`_one_at_a_time`: the run's loop keeps its core); ``pptc run`` starts
    :func:`default_children` of them. ``draw`` splits the figures wanted between them by their expected cost
    (:data:`FIGURE_COST`), sends each child only the columns its figures read, and waits for all
    of them. The guarantees are those of :class:`FigureProcess`, child by child: a child that
    cannot start, dies or answers garbage has its share drawn in this process (while the others
    draw); an error raised in a child is raised here, after every child has ended (the first in
    the order of the shares; the other shares' files may be written); on KeyboardInterrupt, or
    any error here, the children are killed and waited for before it propagates. The files are
    those :func:`write_figures` writes, byte for byte, and returned in its order.

    Parameters
    ----------
    children : int
        How many children to start (at least 1; 2 suits 2 cores).
    """

    def __init__(self, children: int = 2) -> None:
        self._children = [FigureProcess(optional=i > 0) for i in range(max(1, children))]

    def draw(self, out_dir: Path, columns: dict, analysis, violation_time=None, units=None, fmt="png",
             only=None) -> list[Path]:
        """:func:`write_figures` shared out among the children (see :meth:`FigureProcess.draw`)."""
        children, self._children = self._children, []
        if not children:
            return write_figures(out_dir, columns, analysis, violation_time, units, fmt, only)
        return _draw(children, out_dir, columns, analysis, violation_time, units, fmt, only)

    def close(self) -> None:
        """End the children without drawing."""
        children, self._children = self._children, []
        for child in children:
            child.close()


def _draw(children: list, out_dir, columns, analysis, violation_time, units, fmt, only) -> list[Path]:
    """:func:`write_figures` shared out among ``children`` (:class:`FigureProcesses`): those still
    running (an optional one that gave up has ended), or the first if none is."""
    for child in children:
        if child._proc is not None and child._proc.poll() is not None:
            child._kill()           # ended already (gave up, or died): reaped, no share
    children = [c for c in children if c._proc is not None] or children[:1]
    names = [name for name in FIGURES if only is None or name in only]
    shares = _shares(names, analysis, len(children))
    busy = children[:len(shares)]
    for child in children[len(shares):]:
        child.close()
    threads = []
    try:
        loops = [(loop.label, dict(loop.signals)) for loop in analysis]
        messages = [None if child._proc is None else
                    pickle.dumps((str(out_dir), _columns_for(share, analysis, columns), loops, violation_time, units,
                                  fmt, share), protocol=pickle.HIGHEST_PROTOCOL)
                    for child, share in zip(busy, shares)]
        for child, message in list(zip(busy, messages))[1:]:
            thread = threading.Thread(target=child._exchange, args=(message,), daemon=True)
            thread.start()
            threads.append(thread)
        if busy:
            busy[0]._exchange(messages[0])
        written, errors = [], []
        for i, (child, share) in enumerate(zip(busy, shares)):
            if i:
                threads[i - 1].join()
            answer = child._answer
            if answer is None:
                try:
                    written += write_figures(out_dir, columns, analysis, violation_time, units, fmt, only=share)
                except Exception as exc:  # noqa: BLE001 - raised once the other children have ended
                    errors.append(exc)
            elif answer[0] == "ok":
                written += [Path(out_dir) / name for name in answer[1]]
            else:
                errors.append(answer[1])
    except BaseException:
        for child in busy:              # killed first: the exchanges in threads return at once
            proc = child._proc
            if proc is not None:
                proc.kill()
        for thread in threads:
            thread.join()
        for child in busy:
            child._kill()
        raise
    if errors:
        raise errors[0]
    return sorted(written, key=_order(analysis))


_CHILD = ("import signal; signal.signal(signal.SIGINT, signal.SIG_IGN); from pptc.figures.children import serve; "
          "serve(); import os; os._exit(0)")
# the child's program: SIGINT ignored before anything is imported; once its answer is flushed (its
# files closed), it ends without the interpreter's teardown (a tenth of a second with matplotlib
# loaded, which the parent would wait for)


def _warm_up() -> None:
    """Draw a small figure into memory: the first figure of a process pays for loading the fonts,
    the mathtext parser and the PNG writer (about 0.07 s), here while the run goes on."""
    import io

    from . import mpl

    fig, ax = mpl.subplots(figsize=(2, 2))
    ax.plot([0.0, 1.0], [0.0, 1.0], "r--", lw=1.0, label="$y_r$")
    ax.set(xlabel="time (s)", ylabel="aleph $\\|\\hat\\theta_1\\|$ $\\aleph$")
    ax.set_title("warm-up", loc="left")
    legend_above(ax)
    fig.subplots_adjust(left=0.13, right=0.97, top=0.91, bottom=0.12, hspace=0.12)
    fig.savefig(io.BytesIO(), format="png", dpi=110)


IMPORT_LOCK_WAIT_S = 3.0
"""How long a child waits for the import lock (:func:`_one_at_a_time`) before it goes on without."""
DRAW_TIMEOUT_S = 120.0
"""How long :class:`FigureProcess` waits for a child's figures before it kills the child and draws
its share in this process."""


@contextlib.contextmanager
def _one_at_a_time(wait: float = IMPORT_LOCK_WAIT_S):
    """An exclusive ``flock`` on this module's file while a child imports matplotlib and warms up.

    The run's loop takes one core; two children importing at once would take the other and part
    of the loop's (measured: the loop of Example 1 0.5 s slower with two children than without
    figures on this 2-core machine, 0.1 s one after the other). The lock is a scheduling hint,
    never a wait without end: it is tried without blocking for at most ``wait`` seconds (a child
    of another run that was stopped with Ctrl-Z, or any process holding the file, delays the
    figures by that much), and any failure to lock (no ``fcntl``, a file system without locks)
    just lets the child go on. Yields whether the lock was taken (True also where there are no
    locks): an optional child that did not get it ends instead of importing."""
    try:
        import fcntl

        handle = open(__file__, "rb")
    except (ImportError, OSError):
        yield True
        return
    with handle:
        deadline = time.monotonic() + wait
        while True:
            try:
                fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
                locked = True
                break
            except BlockingIOError:
                if time.monotonic() >= deadline:
                    locked = False
                    break
                time.sleep(0.02)
            except OSError:
                locked = None       # no locks here: as if taken
                break
        yield locked is not False   # closing the file releases the lock


def serve() -> None:
    """The child's side of :class:`FigureProcess` (started with SIGINT ignored: :data:`_CHILD`)."""
    import signal
    from types import SimpleNamespace

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    with _one_at_a_time() as locked:
        if not locked and "optional" in sys.argv[1:]:
            return                  # a helper on a busy machine: not worth the import
        import matplotlib.figure  # noqa: F401 - imported now, while the run goes on
        import matplotlib.backends.backend_agg  # noqa: F401

        try:
            _warm_up()
        except Exception:  # noqa: BLE001 - only a head start
            pass
    try:
        message = pickle.load(sys.stdin.buffer)
    except EOFError:            # the parent went away
        return
    if message is None:
        return
    out_dir, columns, loops, violation_time, units, fmt, only = message
    analysis = [SimpleNamespace(label=label, signals=signals) for label, signals in loops]
    try:
        names = [p.name for p in write_figures(Path(out_dir), columns, analysis, violation_time, units, fmt, only)]
        result = ("ok", names)
    except Exception as exc:  # noqa: BLE001 - reported to the parent as the in-process call would raise it
        try:
            blob = pickle.dumps(exc)
        except Exception:  # noqa: BLE001
            blob = None
        result = ("error", blob, f"{type(exc).__name__}: {exc}")
    sys.stdout.buffer.write(pickle.dumps(result))
    sys.stdout.buffer.flush()


if __name__ == "__main__":
    serve()
