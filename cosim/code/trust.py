"""Trusting scenario and sweep files that load Python code from files.

A scenario or sweep file that names a Python file, or a module beside it
(:mod:`cosim.code.entries`), runs that file's code when it is loaded.  The command
line (``cosim run``, ``cosim sweep``) refuses such a file until it is trusted, as
``direnv allow`` does: ``cosim trust FILE`` records, in a per-user store, the SHA-256
of the file's bytes and of every Python file its entries run, for the file and the
files it includes (a sweep's base scenario).  Editing any of them (or a reference
that now finds a new file) makes the file untrusted again.  ``--trust`` runs one
command without the check; ``cosim trust --list`` and ``cosim trust --revoke FILE``
show and remove what is trusted.  Files that only name installed modules
(``controllers.smc:SlidingModeController``) need no trust.

The store is ``$COSIM_TRUST_DIR/trusted.json`` if that variable is set, else
``$XDG_CONFIG_HOME/cosim/trusted.json`` (default ``~/.config/cosim/trusted.json``):
JSON, ``{"version": 1, "files": {absolute path: record}}``, each record holding
``sha256``, ``code`` (source path -> SHA-256), ``entries`` (as listed) and
``trusted_at`` (UTC, ISO 8601).

The check is made once, where a command starts; the Python API
(:func:`cosim.load_scenario`, :meth:`cosim.Scenario.run`, :func:`cosim.study.load_sweep`)
does not check: a program is its author's code.  A program that runs files it received
calls :func:`require_trusted` first.  Sweep workers receive scenarios already checked.
"""

from __future__ import annotations

import contextlib
import datetime
import json
import os
import pathlib
import shlex
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass

from cosim.atomic import atomic_path
from cosim.code.entries import ScannedFile, file_sha256, scan, toml_string
from cosim.errors import UntrustedCode, UserError

from .references import local_sources, set_local_code_guard

try:
    import fcntl
except ImportError:  # pragma: no cover - not POSIX
    fcntl = None  # type: ignore[assignment]

__all__ = ["TRUST_DIR_ENV", "store_path", "require_trusted", "trust", "revoke",
           "trusted_files", "TrustRecord", "Approval", "untrusted_reason", "display_path",
           "entry_point"]

#: Environment variable naming the folder of the trust store (tests, CI, shared setups).
TRUST_DIR_ENV = "COSIM_TRUST_DIR"
STORE_NAME = "trusted.json"
_VERSION = 1


def store_path() -> pathlib.Path:
    """The trust store file (see the module docstring for the lookup).

    Returns
    -------
    pathlib.Path
    """
    folder = os.environ.get(TRUST_DIR_ENV)
    if folder:
        return pathlib.Path(folder).expanduser() / STORE_NAME
    xdg = os.environ.get("XDG_CONFIG_HOME", "")
    config = pathlib.Path(xdg) if xdg and pathlib.Path(xdg).is_absolute() \
        else pathlib.Path.home() / ".config"
    return config / "cosim" / STORE_NAME


@dataclass(frozen=True)
class TrustRecord:
    """One trusted file, as stored.

    Attributes
    ----------
    path : str
        The file (absolute).
    sha256 : str
        SHA-256 of its bytes when trusted.
    code : mapping of str to str
        The Python files its entries ran -> their SHA-256.
    entries : tuple of str
        Its code-loading entries as listed (``components.ctrl.class = "mypd:PD"``).
    trusted_at : str
        When (UTC, ISO 8601).
    """

    path: str
    sha256: str
    code: Mapping[str, str]
    entries: tuple[str, ...]
    trusted_at: str

    def to_json(self) -> dict:
        """The record as stored (the path is its key in the store)."""
        return {"sha256": self.sha256, "code": dict(self.code), "entries": list(self.entries),
                "trusted_at": self.trusted_at}


def _bad_store(path: pathlib.Path, why: str) -> UserError:
    return UserError(f"{path}: the trust store is not valid ({why}); it lists the files "
                     f"trusted with 'cosim trust': fix it, or remove it to trust them again")


def _read_store(path: pathlib.Path) -> dict[str, TrustRecord]:
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        return {}
    except (OSError, UnicodeDecodeError) as exc:
        raise _bad_store(path, f"cannot read it: {exc}") from None
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise _bad_store(path, f"invalid JSON: {exc}") from None
    if not isinstance(doc, dict) or doc.get("version") != _VERSION or \
            not isinstance(doc.get("files"), dict):
        raise _bad_store(path, f'expected {{"version": {_VERSION}, "files": {{...}}}}')
    out = {}
    for file, rec in doc["files"].items():
        try:
            out[file] = TrustRecord(file, str(rec["sha256"]), dict(rec["code"]),
                                    tuple(str(e) for e in rec["entries"]),
                                    str(rec["trusted_at"]))
        except (KeyError, TypeError, ValueError) as exc:
            raise _bad_store(path, f"record of {file}: {type(exc).__name__}: {exc}") from None
    return out


@contextlib.contextmanager
def _locked(path: pathlib.Path) -> Iterator[None]:
    """Hold the store's lock file (one ``cosim trust`` at a time updates the store)."""
    path.parent.mkdir(parents=True, exist_ok=True, mode=0o700)
    if fcntl is None:  # pragma: no cover
        yield
        return
    with open(path.with_name(path.name + ".lock"), "a") as fh:
        fcntl.flock(fh, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)


def _write_store(path: pathlib.Path, records: Mapping[str, TrustRecord]) -> None:
    doc = {"version": _VERSION,
           "files": {k: records[k].to_json() for k in sorted(records)}}
    with atomic_path(path) as tmp:
        tmp.write_text(json.dumps(doc, indent=2) + "\n", encoding="utf-8")
        os.chmod(tmp, 0o600)


def trusted_files() -> list[TrustRecord]:
    """The files of the trust store, sorted by path.

    Returns
    -------
    list of TrustRecord

    Raises
    ------
    cosim.errors.UserError
        The store cannot be read or is not valid (naming it).
    """
    records = _read_store(store_path())
    return [records[k] for k in sorted(records)]


def display_path(path: str | os.PathLike) -> str:
    """``path`` relative to the working directory when inside it, else absolute.

    Parameters
    ----------
    path : str or os.PathLike
        An absolute path.

    Returns
    -------
    str
    """
    p = pathlib.Path(path)
    try:
        return str(p.relative_to(pathlib.Path.cwd().resolve()))
    except ValueError:
        return str(p)


def untrusted_reason(scanned: ScannedFile, record: TrustRecord | None) -> str | None:
    """Why ``scanned`` is not trusted by ``record``; ``None`` if it is (or loads no code).

    Parameters
    ----------
    scanned : ScannedFile
        The file as it is now.
    record : TrustRecord or None
        Its record in the store.

    Returns
    -------
    str or None
        ``"never trusted"``, ``"edited since it was trusted"``, ``"mypd.py edited since
        it was trusted"``, ``"runs a file not trusted before: x.py"``.
    """
    if not scanned.loads_code:
        return None
    if record is None:
        return "never trusted"
    if record.sha256 != scanned.sha256:
        return "edited since it was trusted"
    new = [p for p in scanned.code if p not in record.code]
    if new:
        return f"runs a file not trusted before: {', '.join(display_path(p) for p in new)}"
    edited = [p for p, h in scanned.code.items() if record.code[p] != h]
    if edited:
        return f"{', '.join(display_path(p) for p in edited)} edited since it was trusted"
    return None


@dataclass(frozen=True)
class Approval:
    """The Python files a command may run: checked by :meth:`guard` before each runs.

    Attributes
    ----------
    code : mapping of str to str
        Source path -> SHA-256 approved (``None`` for ``--trust``: anything).
    command : str
        What trusts the files (``cosim trust pd.toml``), named in a refusal.
    """

    code: Mapping[str, str] | None
    command: str = ""

    def with_references(self, values: Iterable[object], base_dir: str | os.PathLike) \
            -> Approval:
        """Also approve the files that the strings ``values`` name (the user's own
        ``--set`` values on the command line), as they are now.

        Parameters
        ----------
        values : iterable
            Any values; the strings that are references to local files count.
        base_dir : str or os.PathLike
            The folder they are resolved against (the scenario's).

        Returns
        -------
        Approval
        """
        if self.code is None:
            return self
        extra = {str(s): file_sha256(s) for v in values if isinstance(v, str)
                 for s in local_sources(v, base_dir)}
        return Approval({**self.code, **extra}, self.command)

    def guard(self, sources: list[pathlib.Path], key: str, value: str) -> None:
        """Refuse to run a source not approved, or changed since it was checked.

        Parameters
        ----------
        sources : list of pathlib.Path
            The Python files about to run.
        key, value : str
            The setting that names them (in the refusal).

        Raises
        ------
        cosim.errors.UntrustedCode
        """
        if self.code is None:
            return
        for s in sources:
            if self.code.get(str(s)) != file_sha256(s):
                raise UntrustedCode(
                    f"{key} = {toml_string(value)} would run {s}, which is not among the "
                    f"trusted code checked when the command started (it changed since, or "
                    f"was not listed); {self.command or 'cosim trust FILE'} after reading it")

    @contextlib.contextmanager
    def enforced(self) -> Iterator[Approval]:
        """Install :meth:`guard` in :mod:`cosim.code.references` for the block."""
        previous = set_local_code_guard(self.guard)
        try:
            yield self
        finally:
            set_local_code_guard(previous)


def _refusal(path: str, scanned: list[ScannedFile], reasons: dict[str, str],
             command: str) -> str:
    lines = [f"{path}: not trusted: it runs Python code from files (a path, or beside "
             f"it); its code-loading entries, as parsed:"]
    for f in scanned:
        if not f.loads_code:
            continue
        shown = path if f is scanned[0] else display_path(f.path)
        lines.append(f"  {shown} ({reasons.get(f.path, 'trusted')}):")
        for e in f.entries:
            runs = ", ".join(display_path(s) for s in e.sources)
            lines.append(f"    {e}    runs {runs}")
    lines.append(f"read these entries and the files they run; to trust them: {command} "
                 f"(or add --trust to run once)")
    return "\n".join(lines)


def require_trusted(path: str | os.PathLike) -> Approval:
    """Check that ``path`` and the files it includes are trusted, if they load code.

    Parameters
    ----------
    path : str or os.PathLike
        A scenario or sweep file, as the user named it (shown in the refusal).

    Returns
    -------
    Approval
        The Python files the command may run (:meth:`Approval.enforced`).

    Raises
    ------
    cosim.errors.UntrustedCode
        Some file loads code and is not trusted, or changed since: the message lists
        every code-loading entry (key path and value as parsed, the files they run)
        and the exact command that trusts them.
    """
    scanned = scan(path)
    command = f"cosim trust {shlex.quote(str(path))}"
    code = {p: h for f in scanned for p, h in f.code.items()}
    if not any(f.loads_code for f in scanned):
        return Approval(code, command)
    records = _read_store(store_path())
    reasons = {f.path: r for f in scanned
               if (r := untrusted_reason(f, records.get(f.path))) is not None}
    if reasons:
        raise UntrustedCode(_refusal(str(path), scanned, reasons, command),
                            [f for f in scanned if f.path in reasons])
    return Approval(code, command)


def trust(path: str | os.PathLike) -> list[ScannedFile]:
    """Record ``path`` and the files it includes (those that load code) as trusted.

    Parameters
    ----------
    path : str or os.PathLike
        A scenario or sweep file.

    Returns
    -------
    list of ScannedFile
        The files recorded, with the entries and code trusted (empty: nothing loads code).

    Raises
    ------
    cosim.errors.UserError
        The file (or one it includes) cannot be read as TOML, or the store is not valid.
    """
    p = pathlib.Path(path).expanduser()
    if not p.is_file():
        raise UserError(f"{path}: no such file to trust")
    found = scan(p)
    for f in found:
        if f.error:
            raise UserError(f"{display_path(f.path)}: {f.error}; nothing trusted")
    scanned = [f for f in found if f.loads_code]
    if not scanned:
        return []
    now = datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds")
    store = store_path()
    with _locked(store):
        records = _read_store(store)
        for f in scanned:
            records[f.path] = TrustRecord(f.path, f.sha256, dict(f.code),
                                          tuple(str(e) for e in f.entries), now)
        _write_store(store, records)
    return scanned


def revoke(path: str | os.PathLike) -> list[str]:
    """Remove ``path`` and the files it includes from the trust store.

    Parameters
    ----------
    path : str or os.PathLike
        A file trusted before (it may have been deleted since).

    Returns
    -------
    list of str
        The files removed (absolute paths).

    Raises
    ------
    cosim.errors.UserError
        None of them is in the store, or the store is not valid.
    """
    files = [f.path for f in scan(path)]
    store = store_path()
    with _locked(store):
        records = _read_store(store)
        removed = [f for f in files if f in records]
        if not removed:
            raise UserError(f"{path}: not trusted (not in the trust store {store})")
        for f in removed:
            del records[f]
        _write_store(store, records)
    return removed


def entry_point(path: str | os.PathLike, *, once: bool = False,
                user_values: Iterable[object] = ()) -> contextlib.AbstractContextManager:
    """The check where a command starts: refuse ``path`` unless trusted, then check each
    Python file before it runs for the rest of the command.

    Parameters
    ----------
    path : str or os.PathLike
        The scenario or sweep file the command was given.
    once : bool
        ``--trust``: no check, this once.
    user_values : iterable
        Values the user typed (``--set``); the files they name are approved as they are.

    Returns
    -------
    context manager
        :meth:`Approval.enforced` of what was checked.

    Raises
    ------
    cosim.errors.UntrustedCode
        See :func:`require_trusted`.
    """
    if once:
        return Approval(None).enforced()
    folder = pathlib.Path(path).expanduser().resolve().parent
    return require_trusted(path).with_references(user_values, folder).enforced()
