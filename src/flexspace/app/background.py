"""Figures drawn in a forked process while the command goes on.

``flexspace run`` draws a variant's figures and GIF (about 4.5 s for the paper scenarios: 2.7 s of
static figures, 1.8 s of animation) and then runs the next variant. On a machine with a second core
the drawing of one variant goes to a child process while the command runs the next variant and draws
its figures: a first run of paper-4.1-verification draws its two variants' figures side by side.

A child is forked, not spawned: it has the result, the robot and matplotlib already loaded, and
nothing is pickled but its answer (the files it wrote, or its exception). It ends with ``os._exit``,
so the parent's exit handlers never run twice. Linux only (fork is not safe where the platform's
libraries are not fork-safe, as on macOS); elsewhere, and with one core, the figures are drawn in
place, as before.
"""

from __future__ import annotations

import os
import signal
import sys


def _forking() -> bool:
    return sys.platform.startswith("linux") and (os.cpu_count() or 1) >= 2


class Drawing:
    """Jobs ``fn(*args)`` run in at most ``jobs`` forked children at once (default: one fewer than the
    cores, the command itself using the last). :meth:`finish` waits for them and returns their answers
    in submission order; the first job's exception (in a child or here) is raised there as the job
    raised it (a full disk stays an OutputError), after the other jobs have ended. Ctrl-C (or any
    exception) in the parent interrupts the children: their atomic writes remove their temporary
    files, as a Ctrl-C in place would."""

    def __init__(self, jobs: int | None = None):
        self.jobs = max(1, (os.cpu_count() or 1) - 1) if jobs is None else jobs
        self.fork = _forking() and self.jobs >= 1
        self.running = []  # (process, reading end of its pipe, slot)
        self.answers = {}

    def submit(self, fn, *args, more: bool = True):
        """Run ``fn(*args)`` in a child if a child's place is free and the command has ``more`` to do
        meanwhile, else here (a command that would only wait for the child draws the figures itself).
        Returns its slot in :meth:`finish`'s answers."""
        slot = len(self.answers) + len(self.running)
        self.running = [job for job in self.running if not self._reap_if_done(job)]
        if not (self.fork and more and len(self.running) < self.jobs):
            try:  # (an error is raised by finish, as a child's is: the jobs before it are kept)
                self.answers[slot] = (True, fn(*args))
            except Exception as e:  # noqa: BLE001 (Ctrl-C is raised at once)
                self.answers[slot] = (False, e)
            return slot
        import multiprocessing

        sys.stdout.flush()  # (what the parent printed must not be printed again by the child)
        sys.stderr.flush()
        ctx = multiprocessing.get_context("fork")
        read, write = ctx.Pipe(duplex=False)
        p = ctx.Process(target=_child, args=(write, fn, args), daemon=True)
        p.start()
        write.close()
        self.running.append((p, read, slot))
        return slot

    def _reap_if_done(self, job) -> bool:
        if job[0].is_alive():
            return False
        self._reap(job, listed=False)
        return True

    def _reap(self, job, listed=True):
        p, read, slot = job
        try:
            answer = read.recv()
        except EOFError:  # killed before it answered (out of memory, a signal)
            p.join()
            answer = (False, RuntimeError(f"the figure process ended with exit code {p.exitcode} before it "
                                          "finished"))
        p.join()
        read.close()
        if listed:
            self.running.remove(job)
        self.answers[slot] = answer

    def finish(self) -> list:
        """Wait for every job; their answers in submission order, or the first job's exception raised."""
        try:
            while self.running:
                self._reap(self.running[0])
        except BaseException:
            self.stop()
            raise
        out = []
        for slot in sorted(self.answers):
            ok, value = self.answers[slot]
            if not ok:
                raise value
            out.append(value)
        return out

    def stop(self):
        """Interrupt the children (SIGINT: their temporary files are removed) and wait for them."""
        for p, _, _ in self.running:
            if p.is_alive():
                os.kill(p.pid, signal.SIGINT)
        for p, read, _ in self.running:
            p.join(5)
            if p.is_alive():
                p.kill()
                p.join()
            read.close()
        self.running = []

    def __enter__(self):
        return self

    def __exit__(self, kind, value, tb):
        if kind is not None:
            self.stop()
        return False


def _child(write, fn, args):
    signal.signal(signal.SIGINT, signal.default_int_handler)  # (the parent's Ctrl-C flag is not this process's)
    code = 0
    try:
        try:
            answer = (True, fn(*args))
        except BaseException as e:  # noqa: BLE001 (sent to the parent, which raises it)
            code = 130 if isinstance(e, KeyboardInterrupt) else 1
            answer = (False, e)
        try:
            write.send(answer)
        except Exception:  # noqa: BLE001 (an exception that does not pickle: its class and message)
            write.send((False, RuntimeError(f"{type(answer[1]).__name__}: {answer[1]}")))
        write.close()
        sys.stdout.flush()
        sys.stderr.flush()
    finally:
        os._exit(code)
