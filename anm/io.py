"""HDF5 files of branches that explain themselves (layout: ``docs/hdf5.md``): reading them back
(:func:`load`, :func:`read_branch`), and the files of time simulations.  Writing a branch is
:mod:`anm.writer`'s (re-exported here).

Reading checks a file's structure before it builds anything from it (the datasets an anm file
holds, their types, and shapes consistent with its harmonics, unknowns, points and steps): a
truncated, damaged or foreign file, or one of a newer format, is an :class:`InputError` that
names the file and says what is wrong, never another exception."""

from __future__ import annotations

import glob
import json
import mmap
import re
from pathlib import Path

import h5py
import numpy as np

from .branch import Branch, Step
from .errors import InputError
from .events import Kind, SpecialPoint
from .floquet import Floquet
from .status import Status
from .system import System
from .version import __version__
from .units import ramp_tables, states_table
from .writer import (FORMAT, FORMAT_VERSION, LAYOUT, header, replacing, save,  # noqa: F401
                     write_branch, write_table)

__all__ = ["FORMAT", "FORMAT_VERSION", "LAYOUT", "SIM_FORMAT", "SIM_FORMAT_VERSION", "load",
           "load_simulation", "open_hdf5", "read_branch", "save", "save_simulation",
           "write_branch"]

#: what other anm files are, for the message on one given where a branch is expected
_OTHER_FORMATS = {
    "anm-simulation": "a time simulation (`anm simulate`): overlay it on a branch with "
                      "`anm plot BRANCH.h5 --overlay FILE`, read it with anm.io.load_simulation",
    "anm-study": "a parameter study (`anm sweep`): read its runs with anm.sweep.load_run",
    "anm-rattle-1": "a rattle simulation (`anm rattle`)",
}
_UPGRADE = "upgrade anm (pip install --upgrade anm) to read it"
_REDO = "write it again (or restore a copy)"


# -- checks shared by the readers ----------------------------------------------------------------

def _text(v) -> str:
    return v.decode("utf-8", "replace") if isinstance(v, bytes) else str(v)


def _one_line(exc) -> str:
    return " ".join(str(exc).split())


class _Reader:
    """Checked access to the attributes and datasets of an open file or group (`what` it should
    be, e.g. "anm branch file"); every problem is an InputError naming the file."""

    def __init__(self, root, source: str, what: str):
        self.root, self.source, self.what = root, source, what

    def error(self, problem: str) -> InputError:
        return InputError(problem, source=self.source)

    def damaged(self, problem: str) -> InputError:
        return self.error(f"damaged {self.what}: {problem}; {_REDO}")

    # attributes

    def value(self, g, name: str, where: str):
        """The value of attribute `name` of `g`, its type checked first: anm writes numbers and
        strings only, and libhdf5 can crash on a damaged variable-length type it is asked to
        read."""
        try:
            tid = h5py.h5a.open(g.id, name.encode()).get_type()
            ok = isinstance(tid, (h5py.h5t.TypeIntegerID, h5py.h5t.TypeFloatID,
                                  h5py.h5t.TypeStringID, h5py.h5t.TypeEnumID))
            if isinstance(tid, h5py.h5t.TypeEnumID):       # h5py's booleans
                ok = tid.get_nmembers() == 2
            if not ok:
                raise self.damaged(f"{where} is of an unexpected HDF5 type")
            return g.attrs[name]
        except InputError:
            raise
        except Exception as exc:  # noqa: BLE001 - an attribute h5py cannot convert
            raise self.damaged(f"{where} cannot be read ({_one_line(exc)})") from None

    def attr(self, name, kind: str, g=None, default=KeyError):
        """Attribute `name` of group `g` (the root) as `kind`: "str", "int" or "bool"."""
        g = self.root if g is None else g
        where = f"attribute `{name}`" + (f" of {g.name.lstrip('/')}" if g is not self.root else "")
        if name not in g.attrs:
            if default is KeyError:
                raise self.damaged(f"{where} is missing")
            return default
        v = self.value(g, name, where)
        if kind == "str":
            if isinstance(v, (str, bytes)):
                return _text(v)
            raise self.damaged(f"{where} is {_show(v)} where a string is expected")
        ok = isinstance(v, (int, np.integer)) and not isinstance(v, (bool, np.bool_))
        if kind == "bool":
            ok = ok or isinstance(v, (bool, np.bool_))
            if ok and int(v) in (0, 1):
                return bool(v)
            raise self.damaged(f"{where} is {_show(v)} where 0 or 1 is expected")
        if not ok:
            raise self.damaged(f"{where} is {_show(v)} where an integer is expected")
        return int(v)

    def names(self, name: str) -> list[str]:
        """A JSON list of distinct names (attribute `variables`)."""
        raw = self.attr(name, "str")
        try:
            v = json.loads(raw)
        except ValueError:
            raise self.damaged(f"attribute `{name}` is not JSON: {_clip(raw)!r}") from None
        if (not isinstance(v, list) or not v or not all(isinstance(x, str) and x for x in v)
                or len(set(v)) != len(v)):
            raise self.damaged(f"attribute `{name}` is {_clip(raw)!r} where a JSON list of "
                               "distinct names is expected")
        return v

    # groups and datasets

    def group(self, name: str, required: bool = True):
        if name not in self.root:
            if required:
                raise self.damaged(f"group {name} is missing")
            return None
        g = self.root[name]
        if not isinstance(g, h5py.Group):
            raise self.damaged(f"{name} is a dataset where a group is expected")
        return g

    def dataset(self, name: str, kinds: str, shape=None, required: bool = True, why: str = ""):
        """The array of dataset `name` (None if absent and not required), checked: its dtype
        kind among `kinds` ("f" float, "i"/"u" integer, "b" bool, "c" complex, "s" string) and
        its shape `shape` (a tuple of sizes, None for any size; None for any shape), read only
        after those checks."""
        obj = self.root.get(name)
        if obj is None:
            if required:
                raise self.damaged(f"dataset {name} is missing")
            return None
        if not isinstance(obj, h5py.Dataset):
            raise self.damaged(f"{name} is a group where a dataset is expected")
        dt = obj.dtype
        kind = "s" if (dt.kind == "S" or h5py.check_string_dtype(dt) is not None) else dt.kind
        if kind not in kinds:
            raise self.damaged(f"dataset {name} holds {_dtype(dt)} where {_kinds(kinds)} "
                               "expected")
        have = obj.shape
        if shape is not None and (len(have) != len(shape) or any(
                n is not None and m != n for m, n in zip(have, shape))):
            want = "(" + ", ".join("any" if n is None else str(n) for n in shape) + \
                ("," if len(shape) == 1 else "") + ")"
            raise self.damaged(f"dataset {name} has shape {have} where {want} is expected"
                               + (f" ({why})" if why else ""))
        try:
            return obj[()]
        except Exception as exc:  # noqa: BLE001 - e.g. a damaged compressed chunk
            raise self.damaged(f"dataset {name} cannot be read ({_one_line(exc)})") from None

    def strings(self, name: str, n: int, required: bool = True, why: str = ""):
        v = self.dataset(name, "s", (n,), required, why)
        return None if v is None else [_text(x) for x in v]

    def scalar_text(self, name: str, required: bool = True):
        v = self.dataset(name, "s", (), required)
        try:
            return None if v is None else v.decode() if isinstance(v, bytes) else str(v)
        except UnicodeDecodeError as exc:
            raise self.damaged(f"dataset {name} is not UTF-8 text ({exc.reason} at byte "
                               f"{exc.start})") from None


def _show(v) -> str:
    text = repr(v.tolist() if isinstance(v, (np.ndarray, np.generic)) else v)
    return _clip(text)


def _clip(text: str, n: int = 60) -> str:
    text = " ".join(str(text).split())
    return text if len(text) <= n else text[:n - 3] + "..."


def _dtype(dt) -> str:
    if dt.kind == "S" or h5py.check_string_dtype(dt) is not None:
        return "strings"
    return "compound data" if dt.names else f"{dt} data"


def _kinds(kinds: str) -> str:
    words = {"f": "real", "i": "integer", "u": "integer", "b": "boolean", "c": "complex",
             "s": "string"}
    seen = list(dict.fromkeys(words[k] for k in kinds))
    return (", ".join(seen[:-1]) + " or " if len(seen) > 1 else "") + seen[-1] + " data is"


REAL, INT, FLAG, NUMBER = "fiu", "iu", "biu", "fiuc"


def open_hdf5(path, what: str):
    """(path, the HDF5 file opened for reading), or an InputError naming the file that says
    why it cannot be opened: missing, a directory, empty, not HDF5, truncated, damaged (its
    global heaps are walked first: libhdf5 can loop or crash on them)."""
    path = Path(path)

    def fail(problem):
        return InputError(f"{problem}", source=str(path))

    if path.is_dir():
        raise fail(f"cannot open: it is a directory, not {what}")
    if not path.exists():
        # the temporary file anm.writer.replacing writes first
        part = next(path.parent.glob(f".{glob.escape(path.stem)}.*.part"
                                     f"{glob.escape(path.suffix)}"), None)
        hint = (f" (only {part.name} exists: the program writing it was interrupted before "
                "it finished)") if part is not None else ""
        raise fail(f"cannot open: no such file{hint}")
    try:
        with open(path, "rb") as fh:
            head = fh.read(512)
        size = path.stat().st_size
    except OSError as exc:
        raise fail(f"cannot open: {exc.strerror or _one_line(exc)}") from None
    if size == 0:
        raise fail(f"empty file (0 bytes) where {what} is expected: it was probably not "
                   "written completely; write it again")
    if head.startswith(_SIGNATURE):
        problem = _global_heaps(path)
        if problem:
            raise fail(f"damaged HDF5 file: {problem}; {_REDO}")
    try:
        return path, h5py.File(path, "r")
    except Exception as exc:  # noqa: BLE001 - h5py says OSError, sometimes others
        msg = _one_line(exc)
        if "truncated file" in msg:
            m = re.search(r"eof = (\d+).*stored_eof = (\d+)", msg)
            sizes = f" ({m.group(1)} of {m.group(2)} bytes)" if m else ""
            raise fail(f"truncated HDF5 file{sizes}: it was cut short (an interrupted copy or "
                       "download, a full disk); copy or write it again") from None
        if not head.startswith(_SIGNATURE):
            looks = ""
            try:
                head.decode("utf-8")
                looks = " (it is a text file: give the .h5 file anm wrote, not a YAML file)"
            except UnicodeDecodeError:
                pass
            raise fail(f"not an HDF5 file{looks}; {what} is expected") from None
        raise fail(f"damaged or truncated HDF5 file ({size} bytes), it cannot be opened "
                   f"({msg}); {_REDO}") from None


_SIGNATURE = b"\x89HDF\r\n\x1a\n"


def _global_heaps(path) -> str | None:
    """What is wrong with the global heap collections of an HDF5 file (where its variable-length
    strings are), or None.  libhdf5 trusts the sizes of a collection's objects: with one of
    them damaged, reading any string of the file can loop forever or crash the process.  So the
    collections (signature ``GCOL``, version 1) are found and walked here first, the way
    libhdf5 walks them (``H5HG__cache_heap_deserialize``)."""
    try:
        with open(path, "rb") as fh, mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ) as m:
            return _walk_heaps(m)
    except (OSError, ValueError):        # not a plain file: h5py will say what it makes of it
        return None


def _walk_heaps(m) -> str | None:
    """The problem of the first damaged collection of the mapped file `m`, or None."""
    n = len(m)
    if n < 16:
        return None
    length = m[14] if m[8] in (0, 1) else m[10]       # the superblock's size of lengths
    if length not in (2, 4, 8):
        return None                      # h5py says what is wrong with the superblock
    header = 8 + length                  # index, references, reserved, size
    key = b"GCOL\x01\x00\x00\x00"
    at = m.find(key)
    while at >= 0:
        size = int.from_bytes(m[at + 8:at + 8 + length], "little")
        end = at + size
        where = f"the global heap (the file's strings) at byte {at}"
        if size < 4096 or end > n:
            return (f"{where} has size {size}, where at least 4096 bytes within the {n} of "
                    "the file are expected")
        p = at + 8 + length
        while p < end and p + header <= end:
            index = int.from_bytes(m[p:p + 2], "little")
            obj = int.from_bytes(m[p + 8:p + header], "little")
            need = header + (obj + 7) // 8 * 8 if index else obj   # free space: all of it
            if need < header or p + need > end:
                return (f"{where} has an object (index {index}) of size {obj}, which does not "
                        "fit in it")
            p += need
        at = m.find(key, max(end, at + 1))
    return None


def _format(r: _Reader, expected: str, latest: int, default_version=None) -> int:
    """Check the `format` attribute and refuse a newer `format_version` than `latest`."""
    fmt = r.value(r.root, "format", "attribute `format`") if "format" in r.root.attrs else None
    fmt = _text(fmt) if isinstance(fmt, (str, bytes)) else fmt
    if not isinstance(fmt, str) or fmt != expected:
        other = _OTHER_FORMATS.get(fmt) if isinstance(fmt, str) else None
        raise r.error(f"not an {r.what} ("
                      + ("it has no attribute `format`" if fmt is None else
                         f"its attribute `format` is {_show(fmt)}") + f", not {expected!r})"
                      + (f": it is {other}" if other else ""))
    version = r.attr("format_version", "int", default=KeyError if default_version is None
                     else default_version)
    if version > latest:
        try:
            by = f"by anm {r.attr('anm_version', 'str')}, "
        except InputError:
            by = ""
        raise r.error(f"{r.what} of format version {version} ({by}newer than this anm "
                      f"{__version__} reads: versions 1 to {latest}): {_UPGRADE}")
    if version < 1:
        raise r.damaged(f"attribute `format_version` is {version} where 1 to {latest} is "
                        "expected")
    return version


# -- branches ------------------------------------------------------------------------------------

def load(path):
    """Read a branch written by :func:`save` (or ``anm continue``); a fold curve's file
    (:func:`anm.twoparam.save_curve`) gives its :class:`anm.twoparam.Curve`.

    A file that is missing, not HDF5, truncated, damaged, of another kind or of a newer format
    than this anm reads is an :class:`InputError` naming the file and saying what is wrong."""
    path, f = open_hdf5(path, "an anm branch file")
    try:
        with f:
            branch = read_branch(f, path)
            if "two_parameter" in f.attrs:     # a curve of special points (anm.twoparam)
                from .twoparam import curve_of_branch

                return curve_of_branch(branch, f.attrs, path)
            return branch
    except InputError:
        raise
    except Exception as exc:  # noqa: BLE001 - the last line of defence, e.g. closing fails
        raise InputError(f"damaged anm branch file: reading it failed ({type(exc).__name__}: "
                         f"{_one_line(exc)}); {_REDO}", source=str(path)) from None


def read_branch(f, path):
    """The branch held by the open HDF5 file or group `f` (the layout of
    :func:`~anm.writer.write_branch`); `path` names it in messages.  Its structure is checked
    first; an unexpected failure while reading is an InputError too ("damaged anm branch
    file")."""
    try:
        return _read_branch(_Reader(f, str(path), "anm branch file"))
    except InputError:
        raise
    except Exception as exc:  # noqa: BLE001 - the last line of defence behind the checks
        raise InputError(f"damaged anm branch file: reading it failed ({type(exc).__name__}: "
                         f"{_one_line(exc)}); {_REDO}", source=str(path)) from None


def _read_branch(r: _Reader) -> Branch:
    _format(r, FORMAT, FORMAT_VERSION)
    H = r.attr("harmonics", "int")
    if H < 1:
        raise r.damaged(f"attribute `harmonics` is {H} where a positive integer is expected")
    variables = r.names("variables")
    parameter = r.attr("parameter", "str")
    if not parameter:
        raise r.damaged("attribute `parameter` is empty")
    code = r.attr("status", "str")
    try:
        status = Status.parse(code)
    except ValueError as exc:
        raise r.damaged(f"attribute `status`: {exc}") from None
    message = r.attr("message", "str", default="")
    stride = r.attr("stride", "int", default=1)
    if stride < 1:
        raise r.damaged(f"attribute `stride` is {stride} where a positive integer is expected")
    primary = r.attr("primary_harmonics", "int", default=H)
    if not 1 <= primary <= H:
        raise r.damaged(f"attribute `primary_harmonics` is {primary} where an integer from 1 "
                        f"to `harmonics` ({H}) is expected")

    W = len(variables) * (2 * H + 1) + 1
    size_why = (f"size n (2H + 1) + 1 = {W} for the n = {len(variables)} variables and "
                f"H = {H} harmonics of the attributes")
    r.group("points")
    U = r.dataset("points/U", REAL, (None, W), why=size_why)
    P = U.shape[0]
    if P == 0:
        raise r.damaged("dataset points/U holds no point")
    _finite(r, "points/U", U)
    g = r.group("steps")
    length = r.dataset("steps/length", REAL, (None,))
    S = len(length)
    if P != S + 1:
        raise r.damaged(f"dataset points/U holds {P} points and steps/length {S} steps, where "
                        "a branch has one point more than steps (its start)")
    for name in ("param", "omega", "s"):      # written for readers of the file, not read back
        r.dataset(f"points/{name}", REAL, (P,), required=False,
                  why=f"one per point of points/U: {P}")
    per_step = f"one per step: {S}"
    s0 = r.dataset("steps/s0", REAL, (S,), why=per_step)
    corrected = r.dataset("steps/corrected", FLAG, (S,), why=per_step)
    residual = r.dataset("steps/residual", REAL, (S,), why=per_step)
    signs = r.dataset("steps/det_sign", REAL, (S,), required=False, why=per_step)
    if signs is None:
        signs = np.full(S, np.nan)
    if not (np.all(np.isfinite(length)) and np.all(length >= 0) and np.all(np.isfinite(s0))):
        raise r.damaged("datasets steps/length and steps/s0 hold negative or non-finite "
                        "arclengths")
    steps = []
    if S or "series" in g:
        slots = r.dataset("steps/slots", INT, (None,), required=False)
        L = W if slots is None else len(slots)
        if slots is not None and (np.any(slots < 0) or np.any(slots >= W)
                                  or len(np.unique(slots)) != L):
            raise r.damaged(f"dataset steps/slots holds positions outside 0..{W - 1} or "
                            "repeated ones")
        series = r.dataset("steps/series", REAL, (S, None, L),
                           why=f"{S} steps of order + 1 coefficients of "
                               + (f"the {L} entries of steps/slots" if slots is not None
                                  else size_why))
        if S and series.shape[1] == 0:
            raise r.damaged("dataset steps/series holds no Taylor coefficient")
        _finite(r, "steps/series", series)
        for k in range(S):
            steps.append(Step(series=series[k], length=float(length[k]), s0=float(s0[k]),
                              corrected=bool(corrected[k]), residual=float(residual[k]),
                              U_end=U[k + 1], slots=slots, full_size=W,
                              det_sign=float(signs[k])))
    stats = {}
    st = r.group("stats", required=False)
    if st is not None:
        for k in st.attrs:
            v = r.value(st, k, f"attribute `{k}` of stats")
            stats[k] = v.item() if isinstance(v, np.generic) or (
                isinstance(v, np.ndarray) and v.shape == ()) else v
    floquet = _read_floquet(r, P)
    accuracy = _read_accuracy(r, P)
    physical = read_table(r, "points/physical", P)
    found = {}
    for name in ("special_points", "events"):
        g = r.group(name, required=False)
        if g is not None and len(g):
            found[name] = _read_points(r, name, W, s0)
    yaml = r.scalar_text("system_yaml")
    subsystem = r.scalar_text("subsystem_yaml", required=False) or None
    r.scalar_text("settings_json", required=False)     # for readers of the file, not read back
    # the system last: the rest is checked without parsing its YAML
    try:
        system = System.from_yaml_text(yaml, source=f"{r.source}#system_yaml")
    except InputError as exc:
        at = f", line {exc.line}" if exc.line else ""
        where = f"{exc.where}: " if exc.where else ""
        raise r.damaged(f"dataset system_yaml{at} (the system's YAML) is not a valid system: "
                        f"{where}{_one_line(exc.message)}") from None
    object.__setattr__(system, "subsystem_text", subsystem or system.subsystem_text)
    b = Branch(system=system, variables=variables, H=H, parameter=parameter, steps=steps,
               points=U, status=status, message=message, stats=stats, stride=stride,
               harmonics=primary)
    b.floquet = floquet(b) if floquet else None
    b.accuracy = accuracy
    b.physical = physical
    g = r.group("quasi_periodic", required=False)
    if g is not None and "lyapunov" in g and "stable" in g:
        b.torus_stability = (np.asarray(g["lyapunov"][()], dtype=float),
                             np.asarray(g["stable"][()], dtype=bool))
    if "events" in found:
        b.events = found["events"][0]
    if "special_points" in found and found["special_points"][1]:
        b.special = found["special_points"][0]
    return b


def read_table(r: _Reader, name: str, P: int):
    """The :class:`anm.units.Table` of group `name` (:func:`anm.writer.write_table`), its
    columns of `P` values checked, or None where the file has none (files before it, systems
    without units)."""
    from .units import Table

    g = r.root.get(name)
    if g is None:
        return None
    if not isinstance(g, h5py.Group):
        raise r.damaged(f"{name} is a dataset where a group is expected")
    raw = r.attr("columns", "str", g=g)
    try:
        columns = json.loads(raw)
    except ValueError:
        columns = None
    if not (isinstance(columns, list) and all(isinstance(c, str) and c for c in columns)):
        raise r.damaged(f"attribute `columns` of {name} is {_clip(raw)!r} where a JSON list of "
                        "column names is expected")
    t = Table()
    for c in columns:
        path = f"{name}/{c.replace('.', '/')}"
        values = r.dataset(path, REAL, (P,), why=f"one per point: {P}")
        d = r.root[path]
        unit = r.attr("unit", "str", g=d, default="")
        meaning = r.attr("meaning", "str", g=d, default="")
        t.add(c, values, unit, meaning)
    return t


def _finite(r: _Reader, name: str, values) -> None:
    """The points and series of a branch are finite (solutions, and the series between them)."""
    if not np.all(np.isfinite(values)):
        raise r.damaged(f"dataset {name} holds NaN or infinite values, where a branch has "
                        "finite ones")


def _read_accuracy(r: _Reader, P: int):
    """The error estimates of the points (anm.accuracy.Estimate), or None (files before them)."""
    g = r.root["points"]
    if "error_estimate" not in g:
        return None
    from .accuracy import Estimate

    per_point = f"one per point of points/U: {P}"
    error = r.dataset("points/error_estimate", REAL, (P,), why=per_point)
    each = r.dataset("points/error_estimates", REAL, (P, None), why=per_point)
    try:
        names = tuple(json.loads(g["error_estimates"].attrs["unknowns"]))
    except (KeyError, ValueError, TypeError):
        raise r.damaged("dataset points/error_estimates lacks its attribute `unknowns` (a JSON "
                        "list of names)") from None
    if len(names) != each.shape[1] or not all(isinstance(n, str) for n in names):
        raise r.damaged(f"points/error_estimates has {each.shape[1]} columns where its "
                        f"`unknowns` names {len(names)}")
    residual = r.dataset("points/natural_residual", REAL, (P,), why=per_point)
    tail = r.dataset("points/harmonic_tail", REAL, (P,), why=per_point)
    unknown = [names[int(np.nanargmax(row))] if np.isfinite(row).any() else "" for row in each]
    return Estimate(error=error.astype(float), unknown=unknown, errors=each.astype(float),
                    residual=residual.astype(float), tail=tail.astype(float), names=names)


def _read_floquet(r: _Reader, P: int):
    """The Floquet results of the points, as a function of the branch (they need its system
    where the file is of version 1), or None; files of earlier versions hold only the
    multipliers and stability (the exponents then follow from the multipliers and the period,
    and whether Hill's selection was clean is unknown: None)."""
    g = r.root["points"]
    if "stable" not in g and "multipliers" not in g:
        return None
    per_point = f"one per point of points/U: {P}"
    stable = r.dataset("points/stable", FLAG, (P,), why=per_point)
    mult = r.dataset("points/multipliers", NUMBER, (P, None), why=per_point)
    D = mult.shape[1]
    r.dataset("points/n_unstable", INT, (P,), required=False, why=per_point)
    period = exps = clean = None
    if any(k in g for k in ("floquet_period", "exponents", "clean")):
        period = r.dataset("points/floquet_period", REAL, (P,), why=per_point)
        exps = r.dataset("points/exponents", NUMBER, (P, D),
                         why=f"as points/multipliers: {(P, D)}")
        clean = r.dataset("points/clean", FLAG, (P,), why=per_point)
    # files before the monodromy method hold Hill's results
    method = r.strings("points/floquet_method", P, required=False, why=per_point) or \
        ["hill"] * P
    bad = sorted(set(method) - {"hill", "monodromy"})
    if bad:
        raise r.damaged(f"dataset points/floquet_method holds {bad[0]!r} where 'monodromy' or "
                        "'hill' is expected")

    def build(branch):
        nonlocal period, exps, clean
        if period is None:
            period = branch.system.period * 2 * np.pi / branch.omega / branch.stride
            with np.errstate(divide="ignore", invalid="ignore"):
                exps = np.log(mult.astype(complex)) / period[:, None]
            clean = [None] * P
        return [Floquet(exponents=exps[i], multipliers=mult[i], stable=bool(stable[i]),
                        n_unstable=int(np.sum(np.abs(mult[i]) > 1 + 1e-7)),
                        clean=None if clean[i] is None else bool(clean[i]),
                        period=float(period[i]), method=method[i])
                for i in range(P)]
    return build


def _read_points(r: _Reader, name: str, W: int, s0) -> tuple[list, bool]:
    """(the special points of group `name`, whether they are the complete analysis); files of
    earlier versions lack step, interval, test_value and name (step found from s)."""
    g = r.root[name]
    S = len(s0)
    kind = r.strings(f"{name}/kind", None)
    K = len(kind)
    kinds = {k.value for k in Kind}
    for k in kind:
        if k not in kinds:
            raise r.damaged(f"dataset {name}/kind holds {_clip(k)!r}, not a kind of special "
                            f"point ({', '.join(sorted(kinds))})")
    why = f"one per entry of {name}/kind: {K}"
    s = r.dataset(f"{name}/s", REAL, (K,), why=why)
    param = r.dataset(f"{name}/param", REAL, (K,), why=why)
    U = r.dataset(f"{name}/U", REAL, (K, W),
                  why=f"one per entry of {name}/kind, of size {W} as points/U")
    _finite(r, f"{name}/U", U)
    step = r.dataset(f"{name}/step", INT, (K,), required=False, why=why)
    if step is None:
        step = np.clip(np.searchsorted(s0, s, side="right") - 1, 0, max(S - 1, 0))
    elif np.any(step < 0) or np.any(step >= max(S, 1)):
        raise r.damaged(f"dataset {name}/step holds a step outside 0..{max(S - 1, 0)} (the "
                        f"branch has {S} steps)")
    names = r.strings(f"{name}/name", K, required=False, why=why)
    labels = r.strings(f"{name}/test", K, required=False, why=why)
    test = r.dataset(f"{name}/test_value", REAL, (K,), required=False, why=why)
    interval = r.dataset(f"{name}/interval", REAL, (K, 2), required=False, why=why)
    omega = r.dataset(f"{name}/omega", REAL, (K,), required=False, why=why)
    mult = r.dataset(f"{name}/multipliers", NUMBER, (K, None), required=False, why=why)
    complete = r.attr("complete", "bool", g=g, default=mult is not None)
    out = [SpecialPoint(kind=kind[i], step=int(step[i]), s=float(s[i]), param=float(param[i]),
                        U=U[i], name=names[i] if names else "",
                        test=float(test[i]) if test is not None else np.nan,
                        label=labels[i] if labels else "",
                        interval=tuple(interval[i]) if interval is not None else (np.nan, np.nan),
                        omega=float(omega[i]) if omega is not None else np.nan,
                        multipliers=mult[i] if mult is not None else None)
           for i in range(K)]
    return out, complete


# -- time simulations ----------------------------------------------------------------------------

SIM_FORMAT = "anm-simulation"
#: the layout of simulation files (files without the attribute are version 1)
SIM_FORMAT_VERSION = 1
SIM_KINDS = ("steady", "sweep-up", "sweep-down", "ramp")


def save_simulation(path, system, kind: str, result, settings: dict | None = None) -> None:
    """Write steady states / sweeps (a list of SteadyState) or a Ramp to HDF5.

    Layout: root attributes format="anm-simulation", format_version, kind ("steady",
    "sweep-up", "sweep-down", "ramp"), anm_version, created, parameter, variables; datasets
    system_yaml, settings_json; for steady states and sweeps ``points/value, rms/<var>,
    peak/<var>, ac_rms/<var>, p2p/<var>, periodic, periods, mismatch, coefficients/<var>
    (P, 2H+1), period_t (P, m), period_Y (P, m, n_state)``; for a ramp ``t, Y, param, phase,
    orders/order_<k>/<var>, order_param``.  A system with units adds ``points/physical`` (a
    ramp: ``physical/samples`` and ``physical/orders``), the tables of :mod:`anm.units`.
    """

    with replacing(path) as tmp, h5py.File(tmp, "w") as f:
        a = header(f, SIM_FORMAT, system)
        a["format_version"] = SIM_FORMAT_VERSION
        a["kind"] = kind
        a["parameter"] = (system.continuation.parameter if system.continuation else "omega") \
            if kind != "ramp" else result.parameter
        f.create_dataset("system_yaml", data=system.text or "")
        if system.subsystem_text:
            f.create_dataset("subsystem_yaml", data=system.subsystem_text)
        f.create_dataset("settings_json", data=json.dumps(settings or {}, indent=1))
        if kind == "ramp":
            a["variables"] = json.dumps(list(result.names))
            for name in ("t", "Y", "param", "phase", "order_param"):
                f.create_dataset(name, data=getattr(result, name), compression="gzip")
            g = f.create_group("orders")
            for k, d in result.orders.items():
                h = g.create_group(f"order_{k}")
                for n, v in d.items():
                    h.create_dataset(n, data=v)
            tables = ramp_tables(system, result)
            if tables is not None:
                for name, t in zip(("samples", "orders"), tables):
                    write_table(f.create_group(f"physical/{name}"), t)
        else:
            states = result
            names = sorted(states[0].coefficients)
            a["variables"] = json.dumps(names)
            g = f.create_group("points")
            g.create_dataset("value", data=[s.value for s in states])
            g.create_dataset("periodic", data=[s.periodic for s in states])
            g.create_dataset("periods", data=[s.periods for s in states])
            g.create_dataset("mismatch", data=[s.mismatch for s in states])
            for key in ("rms", "peak", "ac_rms", "p2p"):
                if key in ("ac_rms", "p2p") and not all(n in getattr(s, key, {})
                                                        for s in states for n in names):
                    continue            # states made without them
                h = g.create_group(key)
                for n in names:
                    h.create_dataset(n, data=[getattr(s, key)[n] for s in states])
            physical = states_table(system, [s.value for s in states], states)
            if physical is not None:
                write_table(g.create_group("physical"), physical)
            h = g.create_group("coefficients")
            for n in names:
                h.create_dataset(n, data=np.array([s.coefficients[n] for s in states]))
            g.create_dataset("period_t", data=np.array([s.t for s in states]), compression="gzip")
            g.create_dataset("period_Y", data=np.array([s.Y for s in states]), compression="gzip")
            g.attrs["state_names"] = json.dumps(list(states[0].names))


def load_simulation(path) -> dict:
    """Read a file of :func:`save_simulation` as a dict of arrays (same names as the layout),
    its root attributes besides (``variables`` as a list).

    Its structure is checked as a branch file's is (:func:`load`): a file that cannot serve is
    an :class:`InputError` naming it."""
    path, f = open_hdf5(path, "an anm simulation file")
    try:
        with f:
            return _read_simulation(_Reader(f, str(path), "anm simulation file"))
    except InputError:
        raise
    except Exception as exc:  # noqa: BLE001 - the last line of defence behind the checks
        raise InputError(f"damaged anm simulation file: reading it failed "
                         f"({type(exc).__name__}: {_one_line(exc)}); {_REDO}",
                         source=str(path)) from None


def _read_simulation(r: _Reader) -> dict:
    f = r.root
    _format(r, SIM_FORMAT, SIM_FORMAT_VERSION, default_version=1)
    kind = r.attr("kind", "str")
    if kind not in SIM_KINDS:
        raise r.damaged(f"attribute `kind` is {_clip(kind)!r}, not one of "
                        f"{', '.join(SIM_KINDS)}")
    variables = r.names("variables")
    r.attr("parameter", "str")
    r.scalar_text("system_yaml", required=False)
    r.scalar_text("settings_json", required=False)
    if kind == "ramp":
        T = None
        for name in ("t", "param", "phase", "Y"):
            v = r.dataset(name, REAL, (T,) if name != "Y" else (T, len(variables)),
                          required=False, why="one row per sample of t" + (
                              f", one column per variable ({len(variables)})"
                              if name == "Y" else ""))
            T = T if v is None else v.shape[0]
        M = len(r.dataset("order_param", REAL, (None,)))
        g = r.group("orders")
        for key in g:
            k = key.removeprefix("order_")
            if not key.startswith("order_") or not k.isdigit():
                raise r.damaged(f"orders/{key} is not an order (order_<k>)")
            r.group(f"orders/{key}")
            for var in f[f"orders/{key}"]:
                if var not in variables:
                    raise r.damaged(f"orders/{key}/{var} is not one of the variables "
                                    f"({', '.join(variables)})")
                r.dataset(f"orders/{key}/{var}", REAL, (M,),
                          why=f"one per entry of order_param: {M}")
    else:
        r.group("points")
        P = len(r.dataset("points/value", REAL, (None,)))
        why = f"one per entry of points/value: {P}"
        for key in ("rms", "peak", "ac_rms", "p2p", "coefficients"):
            if r.group(f"points/{key}", required=key == "peak") is None:
                continue
            for var in variables:
                r.dataset(f"points/{key}/{var}", REAL, (P, None) if key == "coefficients"
                          else (P,), required=key == "peak", why=why)
        r.dataset("points/periodic", FLAG, (P,), required=False, why=why)
        r.dataset("points/periods", INT, (P,), required=False, why=why)
        r.dataset("points/mismatch", REAL, (P,), required=False, why=why)
        t = r.dataset("points/period_t", REAL, (P, None), required=False, why=why)
        r.dataset("points/period_Y", REAL, (P, None if t is None else t.shape[1], None),
                  required=False, why=why + " of points/period_t's samples")
        tables = {"physical": read_table(r, "points/physical", P)}
    if kind == "ramp":
        tables = {"physical/samples": read_table(r, "physical/samples", T),
                  "physical/orders": read_table(r, "physical/orders", M)}
    out = {}
    for k in f.attrs:
        v = r.value(f, k, f"attribute `{k}`")
        out[k] = v.item() if hasattr(v, "item") else v
    out["variables"] = variables
    out["kind"] = kind

    def visit(name, obj):
        if isinstance(obj, h5py.Dataset):
            try:
                out[name] = obj[()]
            except Exception as exc:  # noqa: BLE001 - e.g. a damaged compressed chunk
                raise r.damaged(f"dataset {name} cannot be read ({_one_line(exc)})") from None
    f.visititems(visit)
    for name, t in tables.items():     # the tables with their units (None: none stored)
        out[name] = t
    return out
