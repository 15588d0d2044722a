"""Output folders and files: checked before any work, written atomically, with a manifest.

A study writes into a temporary sibling folder (``.NAME.partial-XXXX`` beside ``NAME``),
lists every file in ``manifest.json`` with its sha256 and size, and renames the folder to
its name at the end: the folder under the target name is complete or absent. A killed run
leaves only the hidden ``.partial`` sibling, which the next run into the same target
removes. A folder that already holds results is replaced whole, and only when the caller
says so (``overwrite=True``, the CLI's ``--overwrite``) and the folder has a manifest (a
study wrote it): ``--out ~ --overwrite`` never deletes a home folder.

:func:`verify` checks a folder against its manifest (``fahvctl verify DIR``).

Examples
--------
>>> import tempfile, pathlib
>>> root = pathlib.Path(tempfile.mkdtemp())
>>> with study_folder(root / "study") as tmp:
...     _ = (tmp / "report.md").write_text("# done")
>>> verify(root / "study").ok
True
"""

from __future__ import annotations

import contextlib
import dataclasses
import datetime as _dt
import hashlib
import json
import os
import secrets
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path

from fahvctl.errors import InputError

__all__ = [
    "MANIFEST",
    "NotAResultsFolder",
    "SAVE_NAME",
    "Verification",
    "check_writable",
    "check_study_target",
    "remove_stale_siblings",
    "save_target",
    "study_folder",
    "write_manifest",
    "verify",
]

MANIFEST = "manifest.json"
"""Name of the manifest inside a results folder."""

_FORMAT = "fahvctl.manifest/1"


class NotAResultsFolder(InputError):
    """The folder has no readable fahvctl manifest (``fahvctl verify`` exit 2)."""


def _sibling_folder(out: Path, tag: str) -> Path:
    """A new, empty hidden folder beside ``out`` (mode 0777 less the umask, unlike mkdtemp)."""
    while True:
        path = out.with_name(f".{out.name}.{tag}-{os.getpid()}-{secrets.token_hex(4)}")
        try:
            path.mkdir(mode=0o777)
        except FileExistsError:  # pragma: no cover - 32 random bits
            continue
        return path


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:  # pragma: no cover - another user's process
        return True
    return True


def remove_stale_siblings(out: Path) -> list[Path]:
    """Remove the temporary siblings of ``out`` left by killed runs (their process is gone).

    Returns
    -------
    list of Path
        The folders removed.
    """
    removed = []
    for tag in ("partial", "old"):
        for path in Path(out).parent.glob(f".{Path(out).name}.{tag}-*-*"):
            pid = path.name.rsplit("-", 2)[-2]
            if path.is_dir() and pid.isdigit() and not _pid_alive(int(pid)):
                shutil.rmtree(path, ignore_errors=True)
                removed.append(path)
    return removed


def _nearest_existing(path: Path) -> Path:
    path = Path(os.path.abspath(path))
    while not path.exists() and path != path.parent:
        path = path.parent
    return path


def check_writable(path: str | Path, what: str = "output") -> None:
    """Check that ``path`` can be created (or replaced), before any work starts.

    The nearest existing folder above ``path`` must be a folder where a file can be created
    (tested by creating and removing one, which also holds for root and read-only mounts).

    Parameters
    ----------
    path : str or Path
        The file or folder to be written.
    what : str, optional
        How the message names it (``"--out"``).

    Raises
    ------
    fahvctl.errors.InputError
        One line naming the path and the reason.
    """
    path = Path(path)
    base = _nearest_existing(Path(os.path.abspath(path)).parent)
    if not base.is_dir():
        raise InputError(f"{what} {path}: {base} is not a folder")
    try:
        fd, probe = tempfile.mkstemp(dir=base, prefix=".fahvctl-write-check-")
    except OSError as exc:
        raise InputError(
            f"{what} {path}: cannot write in {base} ({exc.strerror or type(exc).__name__})"
        ) from None
    os.close(fd)
    os.unlink(probe)


SAVE_NAME = "simulation.npz"
"""File name ``simulate --save DIR/`` writes inside a folder."""


def save_target(text: str | Path, what: str = "--save") -> Path:
    """The ``.npz`` file a ``--save PATH`` writes, checked for writability before any work.

    ``PATH`` ending in a separator, or naming an existing folder, means a file
    :data:`SAVE_NAME` inside that folder (never ``PATH.npz`` beside it); otherwise ``.npz``
    is appended when missing.

    Raises
    ------
    fahvctl.errors.InputError
        The target cannot be written, or is itself a folder.
    """
    raw = os.fspath(text)
    if not raw:
        raise InputError(f"{what}: empty path")
    path = Path(raw)
    if raw.endswith(("/", os.sep)) or path.is_dir():
        path = path / SAVE_NAME
    elif path.suffix != ".npz":
        path = path.with_name(path.name + ".npz")
    if path.is_dir():
        raise InputError(f"{what} {path}: is a folder")
    check_writable(path, what)
    return path


def check_study_target(out: str | Path, overwrite: bool = False, what: str = "--out") -> Path:
    """Check a study's output folder before any work: writable, and free unless overwriting.

    Parameters
    ----------
    out : str or Path
        The folder the study will write.
    overwrite : bool, optional
        Allow replacing a folder that already holds files.
    what : str, optional
        How the messages name it.

    Returns
    -------
    Path
        ``out`` as a Path.

    Raises
    ------
    fahvctl.errors.InputError
        Not writable, not a folder, holding files without ``overwrite``, or holding files
        but no manifest (``overwrite`` replaces only a folder that a study wrote).
    """
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise InputError(f"{what} {out}: exists and is not a folder")
    if out.is_dir() and any(out.iterdir()):
        if not overwrite:
            raise InputError(
                f"{what} {out}: the folder already holds files; pass --overwrite to replace "
                "it whole"
            )
        if not (out / MANIFEST).is_file():
            # --overwrite deletes the folder: only ever one that a study wrote
            raise InputError(
                f"{what} {out}: holds files but no {MANIFEST}, so it is not a fahvctl results "
                "folder; --overwrite replaces only those (move or remove it yourself)"
            )
    check_writable(out, what)
    return out


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with path.open("rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def _files(folder: Path) -> list[str]:
    return sorted(
        p.relative_to(folder).as_posix()
        for p in folder.rglob("*")
        if p.is_file() and p.relative_to(folder).as_posix() != MANIFEST
    )


def write_manifest(folder: str | Path) -> Path:
    """List every file under ``folder`` (but the manifest) with its sha256 and size [bytes].

    Returns
    -------
    Path
        The manifest written, ``folder / "manifest.json"``.
    """
    folder = Path(folder)
    files = {
        rel: {"sha256": _sha256(folder / rel), "size": (folder / rel).stat().st_size}
        for rel in _files(folder)
    }
    doc = {
        "format": _FORMAT,
        "created_utc": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
        "files": files,
    }
    path = folder / MANIFEST
    path.write_text(json.dumps(doc, indent=1) + "\n")
    return path


def _fsync_tree(folder: Path) -> None:
    for p in [*folder.rglob("*"), folder]:
        with contextlib.suppress(OSError):
            fd = os.open(p, os.O_RDONLY)
            try:
                os.fsync(fd)
            finally:
                os.close(fd)


@contextlib.contextmanager
def study_folder(out: str | Path, overwrite: bool = False) -> Iterator[Path]:
    """Write a study into a temporary sibling folder, renamed to ``out`` when done.

    On a clean exit the manifest is written and the folder takes its name (a folder that
    was there, allowed by ``overwrite``, is replaced whole); on an exception the temporary
    folder is removed and ``out`` is left as it was.

    Parameters
    ----------
    out : str or Path
        The final folder.
    overwrite : bool, optional
        Replace a folder that holds files.

    Yields
    ------
    Path
        The temporary folder to write into.
    """
    out = Path(os.path.abspath(out))
    check_study_target(out, overwrite)
    out.parent.mkdir(parents=True, exist_ok=True)
    remove_stale_siblings(out)
    tmp = _sibling_folder(out, "partial")
    try:
        yield tmp
        write_manifest(tmp)
        _fsync_tree(tmp)
        old = None
        if out.exists():
            old = _sibling_folder(out, "old")
            os.rename(out, old)  # onto the empty folder just made: POSIX replaces it
        os.rename(tmp, out)
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


@dataclasses.dataclass(frozen=True, kw_only=True)
class Verification:
    """Result of :func:`verify`.

    Attributes
    ----------
    folder : Path
    ok : bool
        Every listed file is present with its size and sha256, and no other file is there.
    missing, altered, extra : tuple of str
        Relative paths.
    message : str
    """

    folder: Path
    ok: bool
    missing: tuple
    altered: tuple
    extra: tuple
    message: str


def verify(folder: str | Path) -> Verification:
    """Check a results folder against its manifest.

    Parameters
    ----------
    folder : str or Path

    Returns
    -------
    Verification

    Raises
    ------
    NotAResultsFolder
        ``folder`` is not a folder, or has no readable fahvctl manifest.
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise NotAResultsFolder(f"{folder}: not a folder")
    try:
        doc = json.loads((folder / MANIFEST).read_text())
    except FileNotFoundError:
        raise NotAResultsFolder(f"{folder}: no {MANIFEST}, not a fahvctl results folder") from None
    except (OSError, ValueError) as exc:
        raise NotAResultsFolder(
            f"{folder}/{MANIFEST}: unreadable ({type(exc).__name__})"
        ) from None
    files = doc.get("files") if isinstance(doc, dict) else None
    if not isinstance(doc, dict) or doc.get("format") != _FORMAT or not isinstance(files, dict):
        raise NotAResultsFolder(f"{folder}/{MANIFEST}: not a {_FORMAT} manifest")
    present = set(_files(folder))
    missing, altered = [], []
    for rel, entry in sorted(files.items()):
        path = folder / rel
        if rel not in present:
            missing.append(rel)
            continue
        try:
            same = path.stat().st_size == entry["size"] and _sha256(path) == entry["sha256"]
        except (OSError, KeyError, TypeError):
            same = False
        if not same:
            altered.append(rel)
    extra = sorted(present - set(files))
    ok = not (missing or altered or extra)
    parts = [f"{len(files)} files listed"]
    for name, rels in (("missing", missing), ("altered", altered), ("not listed", extra)):
        if rels:
            parts.append(f"{name}: {', '.join(rels)}")
    message = ("intact: " if ok else "NOT intact: ") + "; ".join(parts)
    return Verification(
        folder=folder,
        ok=ok,
        missing=tuple(missing),
        altered=tuple(altered),
        extra=tuple(extra),
        message=message,
    )
