"""The parameter registry: declared beside each module, one store, persisted atomically.

Each module declares its parameters in a `params.py` beside it as a list of `Param`s
(PX4's module.yaml). `ParamStore.default()` collects every module's declarations. Modules
read values once in `update_params()` and re-read them only when `store.generation`
changes. Out-of-range or wrongly typed sets raise `ParamError` and change nothing.

Persistence keeps two copies, `params.json` and the previous good one `params.json.bak`:
a damaged file (truncated, garbage, a refused value) is reported in `load_errors`, moved
aside as `*.corrupt` and the other copy is used; nothing is reset without saying so.
"""
from __future__ import annotations

import importlib
import json
import math
import os
import tempfile
from dataclasses import dataclass
from enum import Enum
from typing import Callable, Iterable


class ParamType(Enum):
    INT32 = 6  # MAV_PARAM_TYPE_INT32
    FLOAT = 9  # MAV_PARAM_TYPE_REAL32


INT32, FLOAT = ParamType.INT32, ParamType.FLOAT


class ParamError(ValueError):
    """A refused parameter operation; the message says what and why."""


@dataclass(frozen=True)
class Param:
    name: str
    type: ParamType
    default: float
    min: float
    max: float
    unit: str = ""
    description: str = ""

    def __post_init__(self) -> None:
        if not (1 <= len(self.name) <= 16) or self.name.upper() != self.name:
            raise ParamError(f"parameter name {self.name!r} must be 1-16 upper-case characters")
        if not self.min <= self.default <= self.max:
            raise ParamError(f"parameter {self.name}: default {self.default} outside [{self.min}, {self.max}]")

    def check(self, value: float) -> float | int:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ParamError(f"{self.name}: value {value!r} is not a number")
        if not math.isfinite(value):
            raise ParamError(f"{self.name}: value {value} is not finite")
        if self.type is INT32:
            if float(value) != int(value):
                raise ParamError(f"{self.name} is INT32; {value} is not an integer")
            value = int(value)
        else:
            value = float(value)
        if not self.min <= value <= self.max:
            raise ParamError(
                f"{self.name} = {value} refused: outside [{_fmt(self.min)}, {_fmt(self.max)}] {self.unit}".rstrip())
        return value


BACKUP_SUFFIX = ".bak"


def _fsync_dir(d: str) -> None:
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


def _fmt(v: float) -> str:
    return str(int(v)) if float(v).is_integer() else f"{v:g}"


# Modules whose params.py declares parameters; add yours here.
PARAM_MODULES = (
    "flightstack.modules.system_params",
    "flightstack.modules.estimator.params",
    "flightstack.modules.nmpc.params",
    "flightstack.modules.mixer.params",
    "flightstack.modules.failure_detector.params",
    "flightstack.modules.commander.params",
    "flightstack.modules.navigator.params",
    "flightstack.modules.envelope.params",
    "flightstack.logger.params",
)


def collect_declarations(module_names: Iterable[str] = PARAM_MODULES) -> list[Param]:
    decls: list[Param] = []
    for mod_name in module_names:
        decls.extend(importlib.import_module(mod_name).PARAMS)
    return decls


class ParamStore:
    def __init__(self, declarations: Iterable[Param], path: str | None = None):
        self._decl: dict[str, Param] = {}
        for p in declarations:
            if p.name in self._decl:
                raise ParamError(f"parameter {p.name} declared twice")
            self._decl[p.name] = p
        self._names = sorted(self._decl)  # PX4 sends params sorted; index = position
        self._values: dict[str, float | int] = {n: self._decl[n].check(self._decl[n].default)
                                                for n in self._names}
        self.generation = 0
        self.path = path
        self.observers: list[Callable[[str, float | int], None]] = []
        self.load_errors: list[str] = []  # one sentence per damaged copy found at start

    @classmethod
    def default(cls, path: str | None = None) -> "ParamStore":
        store = cls(collect_declarations(), path)
        if path:
            store.load_persisted(path)
        return store

    # ---- reading ------------------------------------------------------------------------
    def __contains__(self, name: str) -> bool:
        return name in self._decl

    def __len__(self) -> int:
        return len(self._names)

    def get(self, name: str) -> float | int:
        try:
            return self._values[name]
        except KeyError:
            raise ParamError(f"unknown parameter {name!r}") from None

    def declaration(self, name: str) -> Param:
        try:
            return self._decl[name]
        except KeyError:
            raise ParamError(f"unknown parameter {name!r}") from None

    def names(self) -> list[str]:
        return list(self._names)

    def index(self, name: str) -> int:
        return self._names.index(name)

    def values(self) -> dict[str, float | int]:
        return dict(self._values)

    def non_default(self) -> dict[str, float | int]:
        """The values that differ from their declared defaults (what is persisted)."""
        return {n: self._values[n] for n in self._names
                if self._values[n] != self._decl[n].check(self._decl[n].default)}

    # ---- writing ------------------------------------------------------------------------
    def set(self, name: str, value: float, persist: bool = True) -> bool:
        """Set a value; returns True when it changed. Raises ParamError and changes nothing
        when the name is unknown or the value is out of range."""
        decl = self.declaration(name)
        checked = decl.check(value)
        if self._values[name] == checked:
            return False
        self._values[name] = checked
        self.generation += 1
        if persist and self.path:
            self.save(self.path)
        for obs in self.observers:
            obs(name, checked)
        return True

    def set_many(self, values: dict[str, float]) -> None:
        """All-or-nothing: every value is checked before any is applied."""
        checked = {n: self.declaration(n).check(v) for n, v in values.items()}
        for n, v in checked.items():
            self.set(n, v, persist=False)
        if self.path:
            self.save(self.path)

    def save(self, path: str) -> None:
        """Atomic: write a temporary file beside the target, keep the current file as the
        previous copy (a hard link, so a file is always in place), then rename over it."""
        d = os.path.dirname(os.path.abspath(path))
        os.makedirs(d, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=d, prefix=".params-", suffix=".json")
        try:
            with os.fdopen(fd, "w") as f:
                json.dump(self.non_default(), f, indent=1, sort_keys=True)
                f.flush()
                os.fsync(f.fileno())
            if os.path.exists(path):
                bak_tmp = tmp + ".bak"
                os.link(path, bak_tmp)
                os.replace(bak_tmp, path + BACKUP_SUFFIX)
            os.replace(tmp, path)
            _fsync_dir(d)
        except BaseException:
            for t in (tmp, tmp + ".bak"):
                if os.path.exists(t):
                    os.unlink(t)
            raise

    def load_persisted(self, path: str) -> bool:
        """Start-up load: the file, else its previous copy. A damaged copy is reported in
        `load_errors` (one sentence) and moved aside as `*.corrupt`; returns True when a
        copy was loaded. With both copies damaged the defaults stay, said in load_errors."""
        bak = path + BACKUP_SUFFIX
        damaged = []
        for candidate in (path, bak):
            if not os.path.exists(candidate):
                continue
            try:
                self.load(candidate)
            except ParamError as e:
                damaged.append(candidate)
                why = str(e).replace(f"cannot read parameter file {candidate}: ", "")
                self.load_errors.append(f"Parameter file {candidate} is damaged ({why}); "
                                        f"moved aside as {os.path.basename(candidate)}.corrupt.")
                try:
                    os.replace(candidate, candidate + ".corrupt")
                except OSError:
                    pass
                continue
            if damaged:
                self.load_errors[-1] = self.load_errors[-1][:-1] + \
                    f", using the previous copy {os.path.basename(candidate)}."
                if candidate == bak:  # restore the main copy from the good one
                    saved_path, self.path = self.path, None
                    try:
                        self.save(path)
                    finally:
                        self.path = saved_path
            return True
        if damaged:
            self.load_errors.append("No good parameter copy left: every parameter is at its default.")
        return False

    def load(self, path: str) -> None:
        """Load saved values; a broken file or a refused value raises and changes nothing."""
        try:
            with open(path) as f:
                data = json.load(f)
        except (OSError, ValueError) as e:  # JSON and UTF-8 decode errors are ValueErrors
            raise ParamError(f"cannot read parameter file {path}: {e}") from None
        if not isinstance(data, dict):
            raise ParamError(f"parameter file {path} is not a JSON object")
        saved_path, self.path = self.path, None
        try:
            self.set_many(data)
        finally:
            self.path = saved_path
