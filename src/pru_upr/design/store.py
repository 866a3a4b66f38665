"""The store of a study: every evaluated design in a Parquet dataset, one file per generation.

Layout of a store folder::

    DIR/study.json                      what the study is: space, task, seed, population,
                                        objectives and their fingerprint (SHA-256)
    DIR/evaluations/gen-00000.parquet   generation 0's evaluations, in submission order
    DIR/evaluations/gen-00001.parquet   ...

A generation's file is written (to a temporary name, then renamed) once the whole generation is
evaluated, so a file present is a complete generation; ``pandas.read_parquet(DIR / "evaluations")``
reads the dataset. Resuming reads the complete generations back and refuses a store whose
``study.json`` names another space, task, seed, population or objective list.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import re
from pathlib import Path
from typing import Any

from pru_upr._extras import require
from pru_upr.errors import StoreError

logger = logging.getLogger(__name__)

#: Version of the store layout.
FORMAT = 1
_GEN = re.compile(r"^gen-(\d{5})\.parquet$")


def study_identity(space: Any, task: Any, seed: int, population: int, objectives: tuple[str, ...]) -> dict[str, Any]:
    """The metadata that decides a study's front (everything but the number of generations)."""
    ident = {
        "format": FORMAT,
        "space": space.to_dict(),
        "task": task.to_dict(),
        "seed": int(seed),
        "population": int(population),
        "objectives": list(objectives),
    }
    ident["fingerprint"] = hashlib.sha256(json.dumps(ident, sort_keys=True).encode()).hexdigest()
    return ident


class Store:
    """A study's folder (see the module docstring).

    Args:
        path: The folder (created when missing).
        identity: :func:`study_identity` of the study that uses it.
        resume: Continue the study the folder holds; False refuses a folder that already holds
            evaluations.

    Raises:
        StoreError: ``resume=False`` and the folder holds a study; ``resume=True`` and it holds
            another study (the differing key named) or no study; an unreadable ``study.json``.
    """

    def __init__(self, path: str | os.PathLike[str], identity: dict[str, Any], *, resume: bool) -> None:
        self.path = Path(path)
        self.identity = identity
        self.meta_path = self.path / "study.json"
        self.data_path = self.path / "evaluations"
        if self.path.exists() and not self.path.is_dir():
            raise StoreError(f"store {self.path} is a file, not a folder", path=str(self.path), key="path")
        existing = self._read_meta()
        if existing is None:
            if resume and self.path.exists() and any(self.path.iterdir()):
                raise StoreError(
                    f"cannot resume: {self.path} holds no study ({self.meta_path.name} is missing)",
                    path=str(self.path),
                    key="study.json",
                )
            self.data_path.mkdir(parents=True, exist_ok=True)
            self._write_meta()
            return
        if not resume:
            if self.generations():
                raise StoreError(
                    f"{self.path} already holds a study ({len(self.generations())} generations); resume it "
                    "(resume=True, --resume) or choose another folder",
                    path=str(self.path),
                    key="resume",
                )
            self._write_meta()
            return
        if existing.get("fingerprint") != identity["fingerprint"]:
            names = ("format", "space", "task", "seed", "population", "objectives")
            keys = [k for k in names if existing.get(k) != identity[k]]
            key = keys[0] if keys else "fingerprint"
            raise StoreError(
                f"cannot resume {self.path}: it was written by a study with another {key} "
                f"({_short(existing.get(key))} there, {_short(identity[key])} here); resume it with the same "
                "space, task, seed, population and objectives, or use another folder",
                path=str(self.path),
                key=key,
            )

    def _read_meta(self) -> dict[str, Any] | None:
        if not self.meta_path.exists():
            return None
        try:
            data = json.loads(self.meta_path.read_text(encoding="utf-8"))
        except (OSError, ValueError) as exc:
            raise StoreError(f"cannot read {self.meta_path}: {exc}", path=str(self.path), key="study.json") from exc
        if not isinstance(data, dict):
            raise StoreError(f"{self.meta_path} is not a study's metadata", path=str(self.path), key="study.json")
        return data

    def _write_meta(self) -> None:
        tmp = self.meta_path.with_suffix(".json.tmp")
        tmp.write_text(json.dumps(self.identity, indent=1, sort_keys=True), encoding="utf-8")
        os.replace(tmp, self.meta_path)

    def generations(self) -> list[int]:
        """The complete generations on disk, 0, 1, ... (a gap ends the list)."""
        if not self.data_path.is_dir():
            return []
        found = sorted(int(m.group(1)) for p in self.data_path.iterdir() if (m := _GEN.match(p.name)))
        out = []
        for k, g in enumerate(found):
            if g != k:
                break
            out.append(g)
        return out

    def write(self, generation: int, rows: list[dict[str, Any]]) -> Path:
        """Write one complete generation's evaluations (atomically: temporary file, then rename)."""
        pa = require("pyarrow", extra="design")
        pq = require("pyarrow.parquet", extra="design", package="pyarrow")
        table = pa.Table.from_pylist(rows)
        path = self.data_path / f"gen-{generation:05d}.parquet"
        tmp = path.with_name(path.name + ".tmp")
        pq.write_table(table, tmp)
        os.replace(tmp, path)
        logger.debug("wrote %s (%d evaluations)", path, len(rows))
        return path

    def read(self, generations: list[int]) -> list[list[dict[str, Any]]]:
        """The rows of the given complete generations, in submission order."""
        pq = require("pyarrow.parquet", extra="design", package="pyarrow")
        out = []
        for g in generations:
            path = self.data_path / f"gen-{g:05d}.parquet"
            try:
                out.append(pq.read_table(path).to_pylist())
            except (OSError, ValueError) as exc:
                raise StoreError(f"cannot read {path}: {exc}", path=str(self.path), key=path.name) from exc
        return out


def _short(value: Any) -> str:
    text = json.dumps(value, sort_keys=True)
    if len(text) <= 60:
        return text
    return "sha256 " + hashlib.sha256(text.encode()).hexdigest()[:12]
