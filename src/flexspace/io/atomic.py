"""Every file flexspace writes goes through here: written to a temporary file in the target's
directory, flushed to disk (fsync), given the mode a new file gets (0666 less the umask, so 0644
usually) and renamed over the target (``os.replace``). A failure at any point (a full disk, an
exception in the writer, Ctrl-C) leaves the earlier file as it was and no partial file.

Output paths are also checked here: ``inside(out, name)`` refuses a name that would leave the
output directory, ``writable_dir(out)`` that the directory can be created and written before a
run starts, ``files_free(paths)`` that no file there is the user's own: each directory keeps a
record (``.flexspace-written``: name, size, modification time) of the files flexspace wrote into it,
and a command replaces only those, unchanged since.
"""

from __future__ import annotations

import contextlib
import errno
import os
import re
import tempfile
import threading
import unicodedata
from pathlib import Path

from flexspace.errors import OutputError

_umask_lock = threading.Lock()


def _file_mode() -> int:
    with _umask_lock:  # the only way to read the umask is to set it
        mask = os.umask(0o022)
        os.umask(mask)
    return 0o666 & ~mask


def _fsync_dir(d: Path):
    try:
        fd = os.open(d, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


PARTIAL_GLOB = ".*.part*"  # the temporary files of atomic_path (".<name>.<random>.part<suffix>")


def remove_partial(directory) -> int:
    """Remove the temporary files that writers killed mid-write (SIGKILL, a lost worker) left in
    ``directory``; their targets were never replaced. Returns how many."""
    n = 0
    for p in Path(directory).glob(PARTIAL_GLOB):
        p.unlink(missing_ok=True)
        n += 1
    return n


@contextlib.contextmanager
def atomic_path(path, mkdir: bool = True):
    """Context manager: yields a temporary path next to ``path`` (same suffix, so writers that
    infer the format from it work); when the block ends without an exception the file is fsynced,
    given the normal mode and renamed onto ``path``. On any exception the temporary file is removed
    and ``path`` is untouched. OSError becomes OutputError naming ``path``."""
    path = Path(path)
    if "\0" in str(path):
        raise OutputError(f"{str(path)!r}: cannot write there: a path cannot hold a NUL character")
    refuse_link_loop(path, "cannot write there")
    try:
        for p in path.parents:  # a file where a directory is expected: said so (mkdir says "File exists")
            if p.exists() and not p.is_dir():
                raise OutputError(f"{path}: cannot write there: '{p}' is a file, not a directory")
            if p.exists():
                break
        if mkdir:
            path.parent.mkdir(parents=True, exist_ok=True)
        if path.is_dir():
            raise OutputError(f"{path}: cannot write a file there: it is a directory")
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=f".part{path.suffix}", dir=path.parent)
        os.close(fd)
    except OSError as err:
        raise OutputError(f"{path}: cannot write: {err.strerror or err}") from None
    tmp = Path(tmp)
    try:
        yield tmp
        with open(tmp, "rb+") as f:
            os.fsync(f.fileno())
        os.chmod(tmp, _file_mode())
        os.replace(tmp, path)
    except OSError as err:
        tmp.unlink(missing_ok=True)
        raise OutputError(f"{path}: cannot write: {err.strerror or err} (the earlier file, if any, is unchanged)") from None
    except BaseException as err:
        tmp.unlink(missing_ok=True)
        cause = _os_error_under(err)
        if cause is not None:  # a writer whose clean-up failed on the OSError (matplotlib's PDF writer on a full
            # disk raised AttributeError: 'Stream' object has no attribute 'pos': an internal error, exit 1)
            raise OutputError(f"{path}: cannot write: {cause.strerror or cause} (the earlier file, if any, is "
                              "unchanged)") from None
        raise
    _fsync_dir(path.parent)
    _remember(path)


def _os_error_under(err: BaseException) -> OSError | None:
    """The OSError an exception was raised while handling (its ``__context__`` chain), or None; never for a
    KeyboardInterrupt, which stays the interrupt."""
    if isinstance(err, (KeyboardInterrupt, SystemExit)):
        return None
    seen, e = set(), err.__context__
    while e is not None and id(e) not in seen:
        if isinstance(e, OSError):
            return e
        seen.add(id(e))
        e = e.__context__
    return None


WRITTEN = ".flexspace-written"  # per directory, a line per file flexspace wrote: size, mtime_ns, name


def _written(directory: Path) -> dict:
    """{name: [size, mtime_ns]} from a directory's WRITTEN record (the last line of a name counts)."""
    out = {}
    if not (directory / WRITTEN).is_file():  # none yet, or a pipe in its place (whose read would block): no record
        return out
    try:
        text = (directory / WRITTEN).read_text(encoding="utf-8", errors="replace")
    except OSError:
        return out
    for line in text.splitlines():
        parts = line.split(" ", 2)
        if len(parts) == 3 and parts[0].isdigit() and parts[1].isdigit():
            out[parts[2]] = [int(parts[0]), int(parts[1])]
    return out


def _remember(path: Path) -> None:
    """Append ``path`` (just written) to its directory's WRITTEN record: one short line with O_APPEND,
    so writers in several processes (a sweep's workers) do not lose each other's lines. A record that
    cannot be written only means the file is later treated as the user's (kept), never that it is lost."""
    if "\n" in path.name or "\r" in path.name:
        return
    record = path.parent / WRITTEN
    if record.exists() and not record.is_file():  # a pipe there: an open to write would block until read
        return
    try:
        st = path.stat()
        line = f"{st.st_size} {st.st_mtime_ns} {path.name}\n".encode("utf-8")
        fd = os.open(record, os.O_WRONLY | os.O_CREAT | os.O_APPEND | os.O_NONBLOCK, 0o666)
        try:
            os.write(fd, line)
        finally:
            os.close(fd)
    except OSError:
        pass


def written_by_flexspace(path, record: dict | None = None) -> bool:
    """Whether flexspace wrote the file at ``path`` and it is unchanged since (its record's size and
    modification time; ``record``: its directory's, when already read)."""
    path = Path(path)
    try:
        st = path.stat()
    except OSError:
        return False
    record = _written(path.parent) if record is None else record
    return record.get(path.name) == [st.st_size, st.st_mtime_ns]


@contextlib.contextmanager
def atomic_write(path, mode: str = "w", **open_kw):
    """Context manager: yields an open file (``mode`` "w" or "wb") whose content replaces ``path``
    atomically when the block ends without an exception (see :func:`atomic_path`)."""
    if mode not in ("w", "wb"):
        raise ValueError("atomic_write: mode must be 'w' or 'wb'")
    with atomic_path(path) as tmp:
        with open(tmp, mode, **open_kw) as f:
            yield f
            f.flush()


def write_text(path, text: str) -> Path:
    """``path`` replaced atomically by ``text`` (UTF-8)."""
    with atomic_write(path, "w", encoding="utf-8") as f:
        f.write(text)
    return Path(path)


_SAFE = re.compile(r"^[^/\\\x00-\x1f]+$")


NAME_BYTES = 100
_NOT_PORTABLE = '<>:"|?*'  # not in a Windows file name (and ':' not on macOS's Finder)
_RESERVED = {"CON", "PRN", "AUX", "NUL", *(f"COM{k}" for k in range(1, 10)), *(f"LPT{k}" for k in range(1, 10))}


def safe_name(name: str, what: str) -> str:
    """``name`` if it can be one file name component (no separators, not '.'/'..', no leading dot,
    no control characters, at most NAME_BYTES bytes in UTF-8: two names, their joins and a suffix such as
    '-interrupted.nc' stay within the 255 bytes of a file name), else OutputError naming ``what``."""
    if (not isinstance(name, str) or not name or not _SAFE.match(name) or name.startswith(".")
            or len(name.encode("utf-8", "surrogatepass")) > NAME_BYTES):
        shown = repr(name) if not isinstance(name, str) or len(name) <= 80 else f"{name[:60]!r}... ({len(name)} characters)"
        raise OutputError(f"{what}: {shown} cannot be part of a file name (no '/', '\\\\', leading '.', "
                          f"control characters; at most {NAME_BYTES} bytes in UTF-8)")
    # names that look like another: they make files a user cannot tell apart or type
    if name != name.strip():
        raise OutputError(f"{what}: {name!r} begins or ends with white space; remove it")
    hidden = [c for c in name if unicodedata.category(c) in ("Cc", "Cf", "Cs", "Co", "Cn", "Zl", "Zp")]
    if hidden:
        raise OutputError(f"{what}: {name!r} holds an invisible or control character (U+{ord(hidden[0]):04X}, "
                          f"{unicodedata.name(hidden[0], 'unnamed')}); use visible characters only")
    bad = sorted(set(name) & set(_NOT_PORTABLE))
    if bad:
        raise OutputError(f"{what}: {name!r} holds {bad[0]!r}, which file names cannot hold on every system "
                          f"(none of {_NOT_PORTABLE}); use letters, digits, '-', '_', '.'")
    if name.endswith(".") or name.startswith("-"):
        raise OutputError(f"{what}: {name!r} " + ("ends with '.' (dropped by some file systems)" if name.endswith(".")
                                                   else "begins with '-' (a command line reads it as an option)"))
    if name.split(".")[0].upper() in _RESERVED:
        raise OutputError(f"{what}: {name!r} is a device name on Windows ({name.split('.')[0].upper()}); choose another")
    if unicodedata.normalize("NFC", name) != name:
        raise OutputError(f"{what}: {name!r} is not in Unicode's composed form (NFC; it would look like "
                          f"{unicodedata.normalize('NFC', name)!r} and name another file); write it composed")
    return name


def link_loop(path) -> Path | None:
    """The first of ``path`` and its parents that is a symbolic link in a loop (``a -> b -> a``), or None:
    a path through it names no file (resolve() raises RuntimeError, mkdir says "File exists")."""
    path = Path(path)
    for p in [path, *path.parents]:
        try:
            if not p.is_symlink():
                continue
            os.stat(p)
        except OSError as err:  # (a name too long, no permission: the write that follows names it)
            if err.errno == errno.ELOOP:
                return p
    return None


def refuse_link_loop(path, what: str) -> None:
    loop = link_loop(path)
    if loop is not None:
        raise OutputError(f"{path}: {what}: '{loop}' is a symbolic link in a loop (it leads back to itself: "
                          f"'{loop}' -> '{os.readlink(loop)}'); remove the link or choose another path")


def inside(out, name: str, what: str) -> Path:
    """``out / name``, refused (OutputError naming ``what``) if it would leave ``out``."""
    out = Path(out)
    p = out / name
    refuse_link_loop(p, "cannot be written")
    base = out.resolve()
    if base != p.resolve().parent and base not in p.resolve().parents:
        if p.is_symlink() and (base == p.parent.resolve() or base in p.parent.resolve().parents):
            # the name stays inside: a symbolic link there points out (at the scenario file, say)
            raise OutputError(f"{p}: is a symbolic link to {p.resolve()}, outside the output directory {out}; "
                              "flexspace writes no file through a link out of it (remove the link or choose "
                              "another -o)")
        raise OutputError(f"{what}: {name!r} would be written outside the output directory {out}")
    return p


def not_an_input(out, inputs, what: str) -> None:
    """OutputError when the output file ``out`` is one of the command's input files ``inputs``
    (paths; None skipped): writing it would destroy what the user gave."""
    o = Path(out)
    if not o.exists():
        return
    for p in inputs:
        if p is None or not Path(p).exists():
            continue
        try:
            same = os.path.samefile(o, p)
        except OSError:
            same = False
        if same:
            raise OutputError(f"{what}: {o} is the input file {p}; writing there would destroy it, give another path")


def writable_dir(out) -> Path:
    """Create ``out`` if needed and check a file can be written in it, before any work starts;
    OutputError with one line otherwise (a regular file in the way, no permission, read-only)."""
    out = Path(out)
    refuse_link_loop(out, "cannot be the output directory")
    for p in [out, *out.parents]:
        if p.is_symlink() and not p.exists():  # a dangling link: mkdir would say "File exists"
            raise OutputError(f"{out}: cannot be the output directory: '{p}' is a symbolic link to "
                              f"'{os.readlink(p)}', which does not exist")
        if p.exists() and not p.is_dir():
            raise OutputError(f"{out}: cannot be the output directory: '{p}' is a file")
        if p.exists():
            break
    try:
        out.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=".flexspace-write-test.", dir=out)
        os.close(fd)
        os.unlink(tmp)
    except OSError as err:
        raise OutputError(f"{out}: the output directory cannot be written: {err.strerror or err}") from None
    return out


def files_free(paths, what: str, opt_in: str | None = None) -> None:
    """OutputError when a file to be written is a directory (or a pipe, a device), or an existing file
    flexspace did not write (or that changed since: :func:`written_by_flexspace`), which would be the
    user's own: found before the work that makes it, not when the result is written (a fit or a sweep
    computed for nothing). ``opt_in``: the option that lets the command replace such a file (e.g.
    ``--overwrite``), named in the message; the caller skips this check when it is given."""
    records = {}
    for p in map(Path, paths):
        if p.exists() and not p.is_file():
            kind = "a directory" if p.is_dir() else "not a regular file"
            raise OutputError(f"{p}: {what} writes this file, and it is {kind}; move it or choose another -o")
        if p.is_file() and p.parent not in records:
            records[p.parent] = _written(p.parent)
        if p.is_file() and not written_by_flexspace(p, records[p.parent]):
            raise OutputError(f"{p}: exists and was not written by flexspace (or was changed since); {what} does not "
                              "replace it: move it or choose another -o"
                              + (f", or give {opt_in} to replace it" if opt_in else ""))


def rescue_dir() -> Path:
    """Where a result that could not be saved where asked is kept instead."""
    d = Path(tempfile.gettempdir()) / "flexspace-rescue"
    d.mkdir(parents=True, exist_ok=True)
    return d
