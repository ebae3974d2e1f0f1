"""Safe model files: a versioned ``.npz`` archive with a JSON header, never pickle.

Every fitted model class of probmp, ds and robots implements the model-file protocol
and is registered with :func:`register`::

    @register
    class MyModel:
        state_version = 2          # the layout of this class's state (default 1)

        def to_state(self):
            # JSON-serialisable parameters, and the fitted arrays by name
            return {"n_components": 3}, {"means": self.means_}

        @classmethod
        def from_state(cls, params, arrays):
            # rebuild the fitted model; validate through the public constructors
            ...

        @classmethod
        def upgrade_state(cls, version, params, arrays):
            # only where state_version > 1: turn a state written in layout
            # ``version`` into one of layout ``version + 1``
            return params, arrays

:func:`save` writes ``params`` and ``arrays`` into one ``.npz`` archive whose member
``__header__`` is a UTF-8 JSON document holding the format version, the class name,
the parameters, the shape and dtype of every array and a SHA-256 digest of all of
them. :func:`load` reads it back with ``allow_pickle=False`` and refuses — with a
``ValueError`` naming the problem — an unknown format or version, an unknown class,
a missing or extra array, an array whose shape or dtype disagrees with the header,
and any file whose digest does not match (tampered or truncated). Arrays are stored
bit for bit, so a round trip reproduces predictions exactly.

Each class versions its own state (``state_version``, stored in the file beside the class
name): a file written by an older layout of a class is upgraded one version at a time by
that class's ``upgrade_state`` before ``from_state`` sees it, and a class that moved to
another module is found under its old name through :data:`MOVED_CLASSES`. Files of the
first file format (version 1, before per-class versions) hold version 1 of every class.

Every float array of a file must be finite: a class whose state may hold NaN or inf in
some arrays names them in its class attribute ``nonfinite_arrays`` (e.g. the ±inf clip
bounds of ``ds.flight.model.FlightDynamics``), and :func:`load` refuses any other
non-finite array with a ``ValueError`` naming it. A file that is not an intact probmp
archive is refused with what is wrong (empty, plain text, a pickle, a single ``.npy``,
truncated or damaged, no probmp header, pickled object arrays) — "pickled" is said only
of a file that holds pickled objects.

Models that contain other models (a stabilised DS around a SEDS model, say) store
them with :func:`pack` and rebuild them with :func:`unpack`.
"""

from __future__ import annotations

import hashlib
import importlib
import json
import os
import tempfile
import threading
import zipfile
import zlib
from pathlib import Path

import numpy as np

__all__ = ["FORMAT", "VERSION", "MOVED_CLASSES", "register", "save", "load", "pack", "unpack"]

FORMAT = "probmp-model"
VERSION = 2
_READABLE_VERSIONS = (1, 2)
_HEADER = "__header__"
_TRUSTED_PACKAGES = ("probmp", "ds", "robots")
_REGISTRY: dict[str, type] = {}

#: Classes that moved between modules: the name a model file may hold -> the class's name now.
MOVED_CLASSES: dict[str, str] = {
    "ds.lwpr.LWPR": "probmp.regression.lwpr.LWPR",
    "ds.reservoir.EchoStateNetwork": "probmp.regression.esn.EchoStateNetwork",
    "probmp.pmp.LinearFeedbackPolicy": "probmp.feedback.LinearFeedbackPolicy",
    "ds.flight.FlightDynamics": "ds.flight.model.FlightDynamics",
    "robots.workspace.ReachableSpace": "robots.reachable_space.ReachableSpace",
    "robots.workspace.GraspableSpace": "robots.graspable_space.GraspableSpace",
}


def _class_name(cls: type) -> str:
    return f"{cls.__module__}.{cls.__qualname__}"


def register(cls: type) -> type:
    """Class decorator: make ``cls`` saveable with :func:`save` and :func:`load`.

    The class must define ``to_state(self) -> (params, arrays)`` and the class method
    ``from_state(cls, params, arrays)``; a class whose ``state_version`` is above 1 also
    ``upgrade_state(cls, version, params, arrays) -> (params, arrays)``.
    """
    if not isinstance(cls, type):
        raise TypeError(f"cls must be a class (register is a class decorator), got {type(cls).__name__}")
    for method in ("to_state", "from_state"):
        if not callable(getattr(cls, method, None)):
            raise TypeError(f"{cls.__name__} must define {method} to be registered")
    version = getattr(cls, "state_version", 1)
    if isinstance(version, bool) or not isinstance(version, int) or version < 1:
        raise TypeError(f"{cls.__name__}.state_version must be a positive int, got {version!r}")
    if version > 1 and not callable(getattr(cls, "upgrade_state", None)):
        raise TypeError(f"{cls.__name__} has state_version {version} and must define upgrade_state")
    _REGISTRY[_class_name(cls)] = cls
    return cls


def _lookup(name: str) -> type:
    if not isinstance(name, str) or not name.split(".")[0] in _TRUSTED_PACKAGES:
        raise ValueError(f"model file names class {name!r}, which is not a probmp model")
    name = MOVED_CLASSES.get(name, name)
    if name not in _REGISTRY:
        module = name.rsplit(".", 1)[0]
        try:
            importlib.import_module(module)
        except ImportError as exc:
            raise ValueError(f"model file names class {name!r}, whose module cannot be imported") from exc
    if name not in _REGISTRY:
        raise ValueError(f"model file names class {name!r}, which is not a registered model class")
    return _REGISTRY[name]


def pack(model, prefix: str) -> tuple[dict, dict[str, np.ndarray]]:
    """State of a nested model: ``({"class", "version", "params"}, arrays named prefix/...)``."""
    cls = type(model)
    if _REGISTRY.get(_class_name(cls)) is not cls:
        raise TypeError(f"{cls.__name__} is not a registered probmp model and cannot be saved")
    params, arrays = model.to_state()
    entry = {"class": _class_name(cls), "version": getattr(cls, "state_version", 1), "params": params}
    return entry, {f"{prefix}/{key}": np.asarray(value) for key, value in arrays.items()}


_UNPACKING = threading.local()  # the stack of (full prefix, names claimed by nested models) of unpack


def _check_finite(arrays: dict, names, allowed, full_prefix: str, cls: type) -> None:
    for name in names:
        value = arrays[name]
        if value.dtype.kind in "fc" and name not in allowed and not np.all(np.isfinite(value)):
            raise ValueError(f"model file: array {full_prefix + name!r} holds NaN or inf, which "
                             f"{cls.__name__} does not allow (declared in its nonfinite_arrays)")


def unpack(entry: dict, arrays: dict[str, np.ndarray], prefix: str):
    """Rebuild a model stored with :func:`pack` under ``prefix``.

    Every float array must be finite unless the class names it in its class attribute
    ``nonfinite_arrays`` (a tuple of array names of its own state, default empty):
    a ``ValueError`` names the array otherwise. The arrays of a nested model are
    checked by the nested :func:`unpack` against that model's class.
    """
    if not isinstance(entry, dict) or "class" not in entry or "params" not in entry:
        raise ValueError(f"model file: nested model {prefix!r} has a malformed entry")
    cls = _lookup(entry["class"])
    start = f"{prefix}/"
    own = {key[len(start):]: value for key, value in arrays.items() if key.startswith(start)}
    stack = _UNPACKING.__dict__.setdefault("stack", [])
    if stack:
        stack[-1][1].update(start + key for key in own)  # the parent's names of this model's arrays
    full_prefix = (stack[-1][0] if stack else "") + start
    params = entry["params"]
    stored, current = entry.get("version", 1), getattr(cls, "state_version", 1)
    if isinstance(stored, bool) or not isinstance(stored, int) or not 1 <= stored <= current:
        raise ValueError(f"model file: {entry['class']} state version {stored!r} is not supported "
                         f"(this probmp reads versions 1 to {current})")
    for version in range(stored, current):
        params, own = cls.upgrade_state(version, params, own)
    allowed = frozenset(getattr(cls, "nonfinite_arrays", ()))
    # own arrays first (a name with "/" may belong to a nested model: checked by it, or after)
    _check_finite(own, [name for name in own if "/" not in name], allowed, full_prefix, cls)
    claimed: set = set()
    stack.append((full_prefix, claimed))
    try:
        model = cls.from_state(params, own)
    except ValueError:
        # a class that checks its fields may refuse a non-finite array first: name the array
        _check_finite(own, [name for name in own if "/" in name and name not in claimed], allowed, full_prefix, cls)
        raise
    finally:
        stack.pop()
    _check_finite(own, [name for name in own if "/" in name and name not in claimed], allowed, full_prefix, cls)
    return model


def _digest(header: dict, arrays: dict[str, np.ndarray]) -> str:
    sha = hashlib.sha256()
    sha.update(json.dumps(header, sort_keys=True).encode())
    for name in sorted(arrays):
        sha.update(name.encode())
        sha.update(np.ascontiguousarray(arrays[name]).tobytes())
    return sha.hexdigest()


def save(model, path: str | os.PathLike) -> Path:
    """Save a fitted model to ``path`` (``.npz`` is appended if missing).

    The file is written to a temporary name and moved into place, so an existing
    file is never left half-written.

    Returns
    -------
    path : pathlib.Path
        The file written.
    """
    entry, arrays = pack(model, "model")
    for name, value in arrays.items():
        if value.dtype == object:
            raise TypeError(f"array {name!r} has dtype object; model files hold numeric arrays only")
    header = {
        "format": FORMAT,
        "version": VERSION,
        "model": entry,
        "arrays": {name: {"shape": list(a.shape), "dtype": a.dtype.str} for name, a in arrays.items()},
    }
    header["sha256"] = _digest(header, arrays)
    try:
        header_bytes = np.frombuffer(json.dumps(header).encode("utf-8"), dtype=np.uint8)
    except TypeError as exc:
        raise TypeError(f"{type(model).__name__}.to_state returned parameters that are not JSON: {exc}") from exc
    path = Path(path)
    if path.suffix != ".npz":
        path = path.with_name(path.name + ".npz")
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            np.savez(fh, **{_HEADER: header_bytes}, **arrays)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path


def _describe(head: bytes) -> str:
    """What a file that is not a zip archive looks like, from its first bytes."""
    if head.startswith(b"\x93NUMPY"):
        return "a single .npy array"
    if head[:1] == b"\x80":
        return "a pickle file"
    try:
        text = head.decode("utf-8")
    except UnicodeDecodeError:
        return "not an .npz archive (unrecognised binary content)"
    if all(ch.isprintable() or ch.isspace() for ch in text):
        return "a plain text file"
    return "not an .npz archive (unrecognised binary content)"


def _check_members(path: Path) -> None:
    """Refuse, with the reason, a file that is not an intact .npz archive of numeric arrays."""
    with open(path, "rb") as fh:
        head = fh.read(512)
    if not head:
        raise ValueError(f"{path}: empty file, not a probmp model file (an .npz archive)")
    if not head.startswith(b"PK"):
        raise ValueError(f"{path}: {_describe(head)}, not a probmp model file (an .npz archive)")
    try:
        with zipfile.ZipFile(path) as zf:
            for member in zf.infolist():
                if not member.filename.endswith(".npy"):
                    raise ValueError(f"{path}: member {member.filename!r} is not a numpy array: not a probmp model file")
                with zf.open(member) as fh:
                    try:
                        version = np.lib.format.read_magic(fh)
                        _, _, dtype = (np.lib.format.read_array_header_1_0(fh) if version == (1, 0)
                                       else np.lib.format.read_array_header_2_0(fh))
                    except ValueError as exc:
                        raise ValueError(f"{path}: member {member.filename!r} is not a valid numpy array ({exc})") from exc
                if dtype.hasobject:
                    raise ValueError(f"{path}: array {member.filename[:-4]!r} holds pickled Python objects, "
                                     "which probmp never loads")
            damaged = zf.testzip()
            if damaged is not None:
                raise ValueError(f"{path}: member {damaged!r} is damaged (CRC mismatch)")
    except (zipfile.BadZipFile, EOFError, zlib.error, OSError) as exc:
        raise ValueError(f"{path}: truncated or damaged .npz archive ({type(exc).__name__}: {exc})") from exc


def _read(path: Path) -> tuple[dict, dict[str, np.ndarray]]:
    _check_members(path)
    try:
        with np.load(path, allow_pickle=False) as npz:
            if _HEADER not in npz.files:
                raise ValueError(f"{path}: not a probmp model file (an .npz archive without the {_HEADER} "
                                 "member that probmp.io.save writes)")
            raw = npz[_HEADER]
            arrays = {name: npz[name] for name in npz.files if name != _HEADER}
    except ValueError as exc:
        if "probmp" in str(exc):
            raise
        raise ValueError(f"{path}: unreadable model file ({exc})") from exc
    except (zipfile.BadZipFile, OSError, EOFError, KeyError, zlib.error) as exc:
        raise ValueError(f"{path}: truncated or damaged .npz archive ({exc})") from exc
    if raw.dtype != np.uint8 or raw.ndim != 1:
        raise ValueError(f"{path}: malformed header member (expected JSON bytes, got {raw.dtype} of shape {raw.shape})")
    try:
        header = json.loads(raw.tobytes().decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ValueError(f"{path}: header is not valid JSON ({exc})") from exc
    if not isinstance(header, dict):
        raise ValueError(f"{path}: header is not a JSON object")
    return header, arrays


def load(path: str | os.PathLike):
    """Load a model saved with :func:`save`.

    Raises
    ------
    ValueError
        Saying what is wrong: the file is missing, empty, plain text, a pickle or a
        single .npy rather than an .npz archive, a truncated or damaged archive, an
        .npz without probmp's header, of an unknown format or version, tampered with
        (checksum), holds pickled object arrays, holds NaN or inf in an array its class
        does not allow them in (naming the array), or names a class that is not a
        probmp model.
    TypeError
        If ``path`` is not a str or os.PathLike.
    """
    if not isinstance(path, (str, os.PathLike)):
        raise TypeError(f"path must be a str or os.PathLike, got {type(path).__name__}")
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"path {str(path)!r}: no such model file")
    header, arrays = _read(path)
    if header.get("format") != FORMAT:
        raise ValueError(f"{path}: format {header.get('format')!r} is not {FORMAT!r}")
    if header.get("version") not in _READABLE_VERSIONS:
        raise ValueError(f"{path}: model file version {header.get('version')!r} is not supported "
                         f"(this probmp reads versions {', '.join(map(str, _READABLE_VERSIONS))})")
    spec = header.get("arrays")
    if not isinstance(spec, dict):
        raise ValueError(f"{path}: header has no array table")
    missing = sorted(set(spec) - set(arrays))
    extra = sorted(set(arrays) - set(spec))
    if missing:
        raise ValueError(f"{path}: missing array(s) {missing}")
    if extra:
        raise ValueError(f"{path}: unexpected array(s) {extra}")
    for name, info in spec.items():
        if list(arrays[name].shape) != info.get("shape"):
            raise ValueError(f"{path}: array {name!r} has shape {arrays[name].shape}, header says {info.get('shape')}")
        if arrays[name].dtype.str != info.get("dtype"):
            raise ValueError(f"{path}: array {name!r} has dtype {arrays[name].dtype.str}, header says {info.get('dtype')}")
    stored = header.pop("sha256", None)
    if stored != _digest(header, arrays):
        raise ValueError(f"{path}: checksum mismatch — the file was modified or damaged")
    try:
        return unpack(header.get("model"), arrays, "model")
    except (KeyError, TypeError, IndexError) as exc:
        raise ValueError(f"{path}: model state is malformed ({type(exc).__name__}: {exc})") from exc
