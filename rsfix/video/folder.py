"""Write files into a folder that may hold the user's own files, and never lose one of them.

A :class:`StagedFolder` stages every file in a hidden folder and moves them into place only
when the run succeeds (:meth:`StagedFolder.commit`), each with one atomic ``os.replace``:

- a folder that does not exist yet is created whole by one rename of the staging folder;
- into an existing folder, only the names this run writes are added or (with
  ``overwrite=True``) replaced; every other file stays as it is;
- with ``overwrite=True``, files that an *earlier* rsfix run wrote there and this run does
  not write again (the stale frames of a longer earlier run) are removed, but only those
  that the folder's manifest (:data:`MANIFEST`, a hidden JSON file rsfix keeps there) lists
  with the same size: a file rsfix did not write, or one changed since, is never deleted;
- :meth:`StagedFolder.abort` (a failed or interrupted run) deletes the staging folder and
  leaves the target exactly as it was.
"""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

from rsfix.video.reader import VideoError, reserve_temp_path
from rsfix.video.signals import held_signals

MANIFEST = ".rsfix-manifest.json"


def read_manifest(folder: Path) -> dict[str, int]:
    """The files (name -> size in bytes) that rsfix recorded writing into ``folder`` ({} if none)."""
    try:
        data = json.loads((folder / MANIFEST).read_text())
        files = data.get("files", {})
        return {str(k): int(v) for k, v in files.items()} if isinstance(files, dict) else {}
    except (OSError, ValueError, AttributeError, TypeError):
        return {}  # no manifest, or not one of ours: treat every file as the user's


class StagedFolder:
    """Files for ``folder``, staged until :meth:`commit` (see the module docstring).

    ``path(name)`` returns where to write the file ``name`` (a bare file name) now; the
    caller writes it there. Without ``overwrite``, a name that already exists in ``folder``
    raises :class:`VideoError` (nothing is replaced).
    """

    def __init__(self, folder: str | Path, *, overwrite: bool = False) -> None:
        self.folder = Path(folder)
        self.overwrite = overwrite
        self.names: list[str] = []
        self._taken: set[str] = set()
        if self.folder.exists() and not self.folder.is_dir():
            raise VideoError(f"{self.folder}: exists and is not a folder")
        self._existed = self.folder.is_dir()
        if not self._existed and not self.folder.parent.is_dir():
            raise VideoError(f"{self.folder}: the folder {self.folder.parent} does not exist")
        # Stage inside an existing folder (same file system, and no write access to its
        # parent needed), or beside a new one, which then appears in one rename.
        anchor = self.folder / ".rsfix" if self._existed else self.folder
        with held_signals():  # an interrupt between creating and recording it would orphan it
            self._stage: Path | None = reserve_temp_path(anchor, suffix=".tmp", folder=True)

    def path(self, name: str) -> Path:
        """The staging path of the bare file name ``name`` (VideoError if taken or not bare)."""
        if self._stage is None:
            raise VideoError(f"{self.folder}: write after close")
        if not name or Path(name).name != name or name.startswith(".") or name == MANIFEST:
            raise VideoError(f"{name!r}: not a bare file name")
        if name in self._taken:
            raise VideoError(f"{name}: written twice to {self.folder}")
        if self._existed and not self.overwrite and (self.folder / name).exists():
            raise VideoError(f"{self.folder / name}: exists (use --force to overwrite)")
        self._taken.add(name)
        self.names.append(name)
        return self._stage / name

    def commit(self) -> None:
        """Move every staged file into ``folder``, update its manifest, drop stale rsfix files."""
        if self._stage is None:
            return
        stage, self._stage = self._stage, None
        try:
            sizes = {n: (stage / n).stat().st_size for n in self.names}
            if not self._existed:
                _write_manifest(stage, sizes)
                os.replace(stage, self.folder)
                return
            old = read_manifest(self.folder)
            for n in self.names:
                os.replace(stage / n, self.folder / n)
            kept = {n: s for n, s in old.items() if n not in sizes}
            if self.overwrite:
                # Stale: removed if unchanged; a file changed since is the user's now, and forgotten.
                for n, size in kept.items():
                    _remove_if_unchanged(self.folder / n, size)
                kept = {}
            _write_manifest(self.folder, {**kept, **sizes}, stage)
        finally:
            shutil.rmtree(stage, ignore_errors=True)

    def abort(self) -> None:
        """Delete the staging folder; ``folder`` stays as it was (idempotent)."""
        if self._stage is not None:
            shutil.rmtree(self._stage, ignore_errors=True)
            self._stage = None


def _remove_if_unchanged(path: Path, size: int) -> None:
    """Delete ``path`` if it still is the file rsfix wrote (a plain file of the same size)."""
    try:
        if path.is_file() and not path.is_symlink() and path.stat().st_size == size:
            path.unlink()
    except OSError:
        pass  # a stale frame that cannot be removed is left; the new outputs are in place


def _write_manifest(folder: Path, files: dict[str, int], scratch: Path | None = None) -> None:
    """Write ``folder``'s manifest atomically (through ``scratch``, a folder on the same disk)."""
    text = json.dumps({"generator": "rsfix", "files": dict(sorted(files.items()))}, indent=1)
    tmp = (scratch or folder) / (MANIFEST + ".part")
    tmp.write_text(text)
    os.replace(tmp, folder / MANIFEST)
