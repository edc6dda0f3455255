"""Writing branches to HDF5 files that explain themselves (layout: ``docs/hdf5.md``).

The writer reads a branch through its public fields only, so it sits below :mod:`anm.branch`
(whose :meth:`~anm.Branch.save` calls it); reading files back into branches is
:mod:`anm.io`'s.  Every file anm writes goes through :func:`replacing`: written to a temporary
regular file in the target's folder, then moved over the target, and only over a regular file
(never over a device, a FIFO or a folder); :func:`check_target` says before any computation
whether a target can be written.

Format 2 added the Floquet exponents, period and selection quality, and the special points'
step, name, interval and test values, and the located events; format 1 files read unchanged.
The physical quantities of a system with units (``points/physical``: speed in rpm, the norms
of the unknowns in their units, :func:`anm.units.table`) are optional in both.
"""

from __future__ import annotations

import contextlib
import datetime
import json
import os
import platform
import stat
import tempfile
from pathlib import Path

import h5py
import numpy as np

from .version import __version__

FORMAT = "anm-branch"
FORMAT_VERSION = 2
LAYOUT = ("U = [coefficients of each unknown in the order of `variables`, then the continuation "
          "parameter]; coefficients of one unknown: [c0, c1, s1, ..., cH, sH] with "
          "x(t) = c0 + sum_k ck cos(k tau) + sk sin(k tau), tau = omega t / period")


def _kind(mode: int) -> str:
    for test, name in ((stat.S_ISDIR, "a directory"), (stat.S_ISCHR, "a character device"),
                       (stat.S_ISBLK, "a block device"), (stat.S_ISFIFO, "a FIFO"),
                       (stat.S_ISSOCK, "a socket")):
        if test(mode):
            return name
    return "not a regular file"


def check_target(path, what: str = "output") -> Path:
    """`path` as a Path, or :class:`~anm.errors.InputError` if a file cannot be written there:
    the target exists and is not a regular file (a directory, a device, a FIFO), or its folder
    cannot be created or written (a read-only or kernel filesystem).  Called before a
    computation, so that its result is not lost at the end; creates missing folders."""
    from .errors import InputError

    path = Path(path)
    if not path.name or path.name in (".", ".."):
        raise InputError(f"the {what} path {str(path)!r} names no file: give a file name")
    try:
        mode = os.stat(path).st_mode         # follows a symbolic link to what it names
    except FileNotFoundError:
        mode = None
    except OSError as exc:
        raise InputError(f"cannot write the {what} file {path}: {exc.strerror or exc}; give "
                         "another path") from None
    if mode is not None and not stat.S_ISREG(mode):
        raise InputError(f"the {what} path {path} is {_kind(mode)}, not a regular file: give "
                         "the path of a file to write (it is left as it is)")
    folder = path.parent
    try:
        folder.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(dir=folder, prefix=f".{path.name}.", suffix=".probe")
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise InputError(f"cannot write the {what} file {path}: its folder {folder} is not "
                         f"writable ({exc.strerror or exc}); give another path") from None
    return path


@contextlib.contextmanager
def replacing(path, what: str = "output"):
    """Write a file safely: yields a temporary path (a new regular file in the target's
    folder, with the target's suffix); when the block ends without error it is moved over
    `path`, which must be a regular file or absent (checked again at that moment); on an error
    the temporary file is removed."""
    path = check_target(path, what)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.stem}.",
                               suffix=f".part{path.suffix}")
    os.close(fd)
    tmp = Path(tmp)
    try:
        yield tmp
        check_target(path, what)           # still a regular file or absent
        # the mode a file written in place would have (mkstemp makes it owner-only): that of
        # the file it replaces, else the default under the umask
        try:
            mode = path.stat().st_mode & 0o7777
        except FileNotFoundError:
            umask = os.umask(0)
            os.umask(umask)
            mode = 0o666 & ~umask
        os.chmod(tmp, mode)
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def header(f, fmt: str, system):
    """Attributes every anm file carries: format, versions, time, machine, system name."""
    a = f.attrs
    a["format"] = fmt
    a["anm_version"] = __version__
    a["created"] = datetime.datetime.now(datetime.timezone.utc).isoformat()
    a["machine"] = f"{platform.node()} {platform.machine()} {platform.python_version()}"
    a["system_name"] = system.name
    return a


def save(branch, path, settings: dict | None = None) -> None:
    """Write `branch` to `path` (overwritten).  `settings`: extra run options to record."""

    system = branch.system
    run = {"harmonics": branch.harmonics, "period": system.period}
    if branch.harmonics != branch.H:
        run["auxiliary_harmonics"] = branch.H
    if system.continuation is not None:
        run["continuation"] = system.continuation.to_dict()
    run.update(settings or {})
    with replacing(path) as tmp, h5py.File(tmp, "w") as f:
        write_branch(f, branch, run)


def write_branch(f, branch, run: dict) -> None:
    """Write `branch` into an open HDF5 file or group `f` (the layout of :func:`save`)."""
    system = branch.system
    a = header(f, FORMAT, system)
    a["format_version"] = FORMAT_VERSION
    a["description"] = system.description or ""
    a["parameter"] = branch.parameter
    a["harmonics"] = branch.H
    if branch.harmonics != branch.H:      # the auxiliaries carry more than the primaries
        a["primary_harmonics"] = branch.harmonics
    a["stride"] = branch.stride
    a["period"] = system.period
    a["variables"] = json.dumps(list(branch.variables))
    a["layout"] = LAYOUT
    a["status"] = str(branch.status)
    a["message"] = branch.message
    f.create_dataset("system_yaml", data=system.text or "")
    if system.subsystem_text:       # the train or pump file the equations were generated from
        f.create_dataset("subsystem_yaml", data=system.subsystem_text)
    f.create_dataset("settings_json", data=json.dumps(run, indent=1))
    st = f.create_group("stats")
    for k, v in branch.stats.items():
        st.attrs[k] = v
    g = f.create_group("points")
    g.create_dataset("U", data=branch.points)
    g.create_dataset("param", data=branch.param)
    g.create_dataset("omega", data=branch.omega)
    g.create_dataset("s", data=branch.s)
    if branch.torus is not None:
        _write_torus(f.create_group("quasi_periodic"), branch)
    from .units import table

    physical = getattr(branch, "physical", None)       # read from a file, or made with more
    if physical is None or len(physical) != len(branch):   # columns (a train's mesh forces)
        physical = table(branch)
    if physical is not None:
        write_table(g.create_group("physical"), physical)
    g = f.create_group("steps")
    if branch.steps:
        # on a harmonic lattice only the solved entries (positions: `slots`; the rest is zero)
        g.create_dataset("series", data=np.stack([s.series for s in branch.steps]),
                         compression="gzip")
        if branch.steps[0].slots is not None:
            g.create_dataset("slots", data=branch.steps[0].slots)
    g.create_dataset("length", data=np.array([s.length for s in branch.steps], dtype=float))
    g.create_dataset("s0", data=np.array([s.s0 for s in branch.steps], dtype=float))
    g.create_dataset("corrected", data=np.array([s.corrected for s in branch.steps], dtype=bool))
    g.create_dataset("residual", data=np.array([s.residual for s in branch.steps], dtype=float))
    g.create_dataset("det_sign", data=np.array([s.det_sign for s in branch.steps], dtype=float))
    if branch.has_stability():
        g = f["points"]
        fl = branch.floquet
        g.create_dataset("stable", data=branch.stable)
        g.create_dataset("multipliers", data=branch.multipliers)
        g.create_dataset("n_unstable", data=np.sum(np.abs(branch.multipliers) > 1 + 1e-7,
                                                   axis=1))
        g.create_dataset("exponents", data=np.array([q.exponents for q in fl]))
        g.create_dataset("floquet_period", data=np.array([q.period for q in fl], dtype=float))
        g.create_dataset("clean", data=np.array([bool(q.clean) for q in fl]))
        g.create_dataset("floquet_method", data=np.array([q.method for q in fl], dtype="S9"))
    acc = getattr(branch, "accuracy", None)
    if acc is not None and len(acc.error) == len(branch):
        g = f["points"]
        d = g.create_dataset("error_estimate", data=acc.error)
        d.attrs["meaning"] = ("estimated relative error of the worst unknown (anm.accuracy): "
                              "max_t |delta_i| / max_t |y_i| of the Newton correction of the "
                              "natural equations on a fine grid")
        d = g.create_dataset("error_estimates", data=acc.errors)
        d.attrs["unknowns"] = json.dumps(list(acc.names))
        g.create_dataset("natural_residual", data=acc.residual)
        g.create_dataset("harmonic_tail", data=acc.tail)
    # the special-point analysis where it was made (folds with multipliers, period doublings,
    # Neimark-Sacker, branch points: attribute complete = 1), else the located events
    complete = branch.special is not None
    special = branch.special if complete else (branch.located_events() if branch.steps else [])
    _write_points(f.create_group("special_points"), special, branch.points.shape[1], complete)
    if branch.steps:
        _write_points(f.create_group("events"), branch.located_events(),
                      branch.points.shape[1], False)


def write_table(g, table) -> None:
    """The columns of an :class:`anm.units.Table` into group `g`: ``speed`` and
    ``<unknown>/<norm>`` (the column ``"<unknown>.<norm>"``), each with its attributes `unit`
    and `meaning`; the attribute `columns` of `g` lists them in order (JSON)."""
    for name, values in table.columns.items():
        d = g.create_dataset(name.replace(".", "/"), data=values)
        d.attrs["unit"] = table.units[name]
        d.attrs["meaning"] = table.meanings[name]
    g.attrs["columns"] = json.dumps(list(table.columns))


def _write_points(g, special, size: int, complete: bool) -> None:
    """Special points (anm.events.SpecialPoint) as columns of group `g`."""
    g.attrs["complete"] = int(complete)
    g.create_dataset("kind", data=[str(p.kind) for p in special], dtype=h5py.string_dtype())
    g.create_dataset("name", data=[p.name for p in special], dtype=h5py.string_dtype())
    g.create_dataset("step", data=np.array([p.step for p in special], dtype=np.int64))
    g.create_dataset("param", data=np.array([p.param for p in special], dtype=float))
    g.create_dataset("s", data=np.array([p.s for p in special], dtype=float))
    g.create_dataset("interval", data=np.array([p.interval for p in special],
                                               dtype=float).reshape(len(special), 2))
    g.create_dataset("test_value", data=np.array([p.test for p in special], dtype=float))
    g.create_dataset("omega", data=np.array([p.omega for p in special], dtype=float))
    g.create_dataset("U", data=np.array([p.U for p in special], dtype=float).reshape(
        len(special), size))
    g.create_dataset("test", data=[p.label for p in special], dtype=h5py.string_dtype())
    if special and all(p.multipliers is not None for p in special):
        g.create_dataset("multipliers", data=np.array([p.multipliers for p in special]))


def _write_torus(g, branch) -> None:
    """A quasi-periodic branch's torus: the second frequency, the truncation set, the second
    frequency and the RMS over the torus at every point, its stability where computed."""
    t = branch.torus
    g.attrs["frequency"] = t.frequency
    g.attrs["harmonics2"] = t.H2
    g.attrs["free"] = int(t.free)
    g.attrs["truncation"] = (f"box |k1| <= {branch.harmonics}, |k2| <= {t.H2} (k1 of omega/"
                             f"period, k2 of {t.frequency})")
    g.attrs["layout"] = ("unknown x is x@c0, x@c1, x@s1, ... x@sH2: its parts 1, cos theta2, "
                         "sin theta2, ..., each a Fourier series in tau (the points' layout)")
    k = [(k1, k2) for k1 in range(branch.harmonics + 1) for k2 in range(-t.H2, t.H2 + 1)
         if k1 > 0 or k2 >= 0]
    d = g.create_dataset("lines_k", data=np.array(k, dtype=np.int32))
    d.attrs["meaning"] = "the (k1, k2) of the spectral lines k1 omega/period + k2 omega2 kept"
    g.create_dataset("omega2", data=branch.omega2)
    r = g.create_group("rms")
    for name in t.names:
        r.create_dataset(name, data=branch.rms(name))
    stab = getattr(branch, "torus_stability", None)
    if stab is not None and len(stab[1]) == len(branch):
        d = g.create_dataset("lyapunov", data=stab[0])
        d.attrs["meaning"] = ("Lyapunov exponents along the torus (anm.quasiperiodic.lyapunov),"
                              " largest first [1/time]")
        g.create_dataset("stable", data=np.asarray(stab[1], dtype=bool))
