"""A run that outlives its own process: when an FMU ends the process (``os._exit``, a segmentation
fault, an abort) or something kills it, another process finishes the run folder.

:class:`DeathWatch` keeps the run's unwritten rows and the master's call trace in shared memory
(:class:`pptc.results.ring.RowRing`) and starts a small watcher process (:mod:`pptc.runner.watcher`)
that waits, blocked on a pipe, for this process to end. The pipe's other end is only ever held by
this process, so the watcher wakes when it ends, however it ends. If the run had not written its
summary.json by then, the watcher appends the rows results.csv was missing (exactly as the writer
would have written them) and writes summary.json with status ``error``, the instance and the FMI
call that was running, and its time; then it prints one line. It finishes the run's own folder
and results.csv (a descriptor and an inode taken at the start): a folder moved or replaced, or a
results.csv removed, replaced or made a link, is said so, never written through. ``pptc run`` uses it; the API and
study points do not (a process of the caller's would be started and watched for every run). The
watcher holds a copy of the run folder's lock (:func:`pptc.runner.outdir.lock_descriptor`): no
other run can take the folder before the watcher has finished it.

Why a watcher and not a supervising parent: the run keeps its process (its pid, its signals, its
process group, its exit code; the CLI's signal handling is unchanged), and a watcher is started in
a few milliseconds, next to the run. What it costs the loop (a store per FMU call, a row packed per
recorded point) is measured by ``python bench/call_trace.py`` and written in docs/performance.md.

Not for runs that record String variables: their rows are not numbers, the ring keeps none of
them (the trace still names the call).
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

from ..master.calls import FUNCTIONS, STRIDE
from ..results.ring import RowRing, row_format
from .outdir import lock_descriptor

__all__ = ["DeathWatch", "WATCHER"]

WATCHER = Path(__file__).with_name("watcher.py")
"""The watcher's script (run as a file: :mod:`pptc.runner.watcher` says why)."""


class DeathWatch:
    """The ring of a run and its watcher process (see the module docstring).

    Parameters
    ----------
    prepared : pptc.runner.prepare.PreparedRun
        The run (its co-simulation gets :attr:`ring`'s trace).
    out_dir : Path
        The run folder.
    summary : pptc.results.summary.RunSummary
        The run's summary as it starts: what the watcher completes.
    """

    def __init__(self, prepared, out_dir: Path, summary) -> None:
        sim, scenario = prepared.sim, prepared.scenario
        meta = {"results": str(Path(out_dir) / "results.csv"), "out_dir": str(out_dir),
                "summary": summary.as_dict(), "instances": [s.name for s in sim.system.instances],
                "functions": list(FUNCTIONS), "stride": STRIDE,
                "start": scenario.start, "step": scenario.step, "pid": os.getpid(),
                "started": time.time()}
        self.ring = RowRing(row_format([sim.variable_type(r) for r in prepared.record]), meta)
        sim.trace = self.ring.trace
        self._lock = lock_descriptor(out_dir)
        self._out_dir = Path(out_dir)
        self._pipe: int | None = None
        self.process: subprocess.Popen | None = None

    def start(self) -> None:
        """Start the watcher (after any process this one forks without exec is started: such a child
        would hold the pipe open). Without a watcher (it could not be started) the run goes on as
        before."""
        read, write = os.pipe()
        folder, identity = self._own_folder()
        keep = (read, self.ring.fd) + tuple(fd for fd in (self._lock, folder) if fd is not None)
        try:
            self.process = subprocess.Popen([sys.executable, "-P", str(WATCHER), str(read), str(self.ring.fd),
                                             "-" if folder is None else str(folder), identity],
                                            pass_fds=keep,
                                            stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                                            start_new_session=True, close_fds=True)
            self._pipe = write
        except OSError:
            os.close(write)
        finally:
            os.close(read)
            if folder is not None:
                os.close(folder)

    def _own_folder(self) -> tuple[int | None, str]:
        """A descriptor of the run folder and ``device:inode`` of its results.csv, for the watcher:
        it finishes the run's own folder and file, not what may be put at their paths later."""
        try:
            folder = os.open(self._out_dir, os.O_RDONLY | os.O_DIRECTORY | os.O_NOFOLLOW)
        except OSError:
            return None, "-"
        try:
            st = os.stat("results.csv", dir_fd=folder, follow_symlinks=False)
            return folder, f"{st.st_dev}:{st.st_ino}"
        except OSError:
            return folder, "-"

    def summary_written(self) -> None:
        """The run wrote its summary.json: the watcher has nothing to do."""
        self.ring.summary_written()

    def close(self, abandoned: bool = False) -> None:
        """Let the watcher go (it reads that the summary was written and ends). ``abandoned``: a loop
        thread was left in an FMU call and may still write the trace, so the memory stays mapped."""
        self.ring.summary_written()       # this process ends the run itself: the watcher does nothing
        if self._pipe is not None:
            os.close(self._pipe)
            self._pipe = None
            assert self.process is not None         # the pipe is kept only once the watcher started
            try:
                self.process.wait(timeout=2)
            except subprocess.TimeoutExpired:
                pass
        if not abandoned:
            self.ring.close()
