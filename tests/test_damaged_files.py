"""Damaged, truncated and foreign result files, and the arguments of `anm plot` (issue 22).

A real small branch file (and a simulation file) is damaged in every way listed below; each
damaged file must be refused by the readers with an InputError that names it (exit 2 with one
line on the command line: `anm plot`, `anm plot --overlay`, `anm continue --from`), or read back
as a branch whose parts agree with each other; never another exception.
"""

import hashlib
import json
import re
import shutil

import h5py
import numpy as np
import pytest

import anm
from anm.cli import main
from anm.io import load_simulation, save_simulation
from anm.timeint import SteadyState
from anm.writer import FORMAT_VERSION

from conftest import DUFFING_YAML, SYSTEMS


# -- the good files --------------------------------------------------------------------------

@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    return tmp_path_factory.mktemp("damaged")


@pytest.fixture(scope="module")
def good(folder):
    """A small branch with stability and a fold (a special point and an event to damage)."""
    system = anm.load_system(SYSTEMS / "duffing.yaml")
    b = anm.continuation(system, harmonics=3, max_steps=3, start=1.08, end=1.3, stability=True)
    assert b.has_stability() and len(b.special) == 1 and len(b.events) == 1
    path = folder / "good.h5"
    b.save(path)
    return path


@pytest.fixture(scope="module")
def good_sim(folder, good):
    """A sweep file of the branch's system (its values made from the branch: the layout is what
    is tested here, not the time integration)."""
    b = anm.load(good)
    m = 16
    states = []
    for i, U in enumerate(b.points):
        coefficients = {v: b.coefficients(v, U) for v in b.variables}
        states.append(SteadyState(
            value=float(U[-1]), names=("x", "v"), t=np.linspace(0, 1, m),
            Y=np.full((m, 2), float(i)), coefficients=coefficients,
            rms={v: float(b.rms(v, U)) for v in b.variables},
            peak={v: float(b.amplitude(v, U=U)) for v in b.variables}, periodic=True,
            periods=10, mismatch=1e-9, message="", y_end=np.zeros(2)))
    path = folder / "sim.h5"
    save_simulation(path, b.system, "sweep-up", states)
    return path


# -- damage ----------------------------------------------------------------------------------

def _items(path):
    """(datasets, groups, attributes (group, name)) of a file."""
    datasets, groups, attrs = [], [], [("/", k) for k in h5py.File(path).attrs]
    with h5py.File(path) as f:
        def visit(name, obj):
            (datasets if isinstance(obj, h5py.Dataset) else groups).append(name)
            attrs.extend((name, k) for k in obj.attrs)
        f.visititems(visit)
    return datasets, groups, attrs


def _wrong_dtype(kind, shape):
    if kind in "SO":
        return np.zeros(shape)
    return np.full(shape, b"x", dtype="S1")


def _edits(path):
    """(name, function editing an open file) for every structural damage of the file."""
    datasets, groups, attrs = _items(path)
    with h5py.File(path) as f:
        shapes = {n: f[n].shape for n in datasets}
        values = {n: f[n][()] for n in datasets}
        kinds = {n: f[n].dtype.kind for n in datasets}

    def replace(name, data):
        def edit(f):
            if name in f:
                del f[name]
            f[name] = data
        return edit

    def set_attr(group, name, value):
        def edit(f):
            f[group].attrs[name] = value
        return edit

    def delete(name):
        def edit(f):
            del f[name]
        return edit

    def delete_attr(group, name):
        def edit(f):
            del f[group].attrs[name]
        return edit

    def group_instead(name):
        def edit(f):
            del f[name]
            f.create_group(name)
        return edit

    out = []
    for group, name in attrs:
        out.append((f"attribute {group}:{name} deleted", delete_attr(group, name)))
    for name in datasets:
        out.append((f"dataset {name} deleted", delete(name)))
        out.append((f"dataset {name} of wrong dtype",
                    replace(name, _wrong_dtype(kinds[name], shapes[name]))))
        v = values[name]
        out.append((f"dataset {name} of wrong shape",
                    replace(name, np.stack([v, v], axis=-1) if shapes[name] else np.array([v, v]))))
        if shapes[name] and shapes[name][0] > 0:
            out.append((f"dataset {name} one entry short", replace(name, v[:-1])))
        out.append((f"group in place of dataset {name}", group_instead(name)))
    for name in groups:
        out.append((f"group {name} deleted", delete(name)))
        out.append((f"dataset in place of group {name}", replace(name, np.zeros(3))))
    return out, set_attr, replace


def _branch_values(set_attr, replace):
    """Damaged contents of the attributes and datasets of a branch file."""
    return [
        ("variables not JSON", set_attr("/", "variables", "[x, v")),
        ("variables a JSON mapping", set_attr("/", "variables", '{"x": 1}')),
        ("variables a JSON string", set_attr("/", "variables", '"x"')),
        ("variables JSON numbers", set_attr("/", "variables", "[1, 2, 3]")),
        ("variables an empty list", set_attr("/", "variables", "[]")),
        ("variables repeated", set_attr("/", "variables", '["x", "x", "r"]')),
        ("variables one short", set_attr("/", "variables", '["x", "v"]')),
        ("variables a number", set_attr("/", "variables", 3)),
        ("harmonics negative", set_attr("/", "harmonics", -1)),
        ("harmonics zero", set_attr("/", "harmonics", 0)),
        ("harmonics one more", set_attr("/", "harmonics", 4)),
        ("harmonics a string", set_attr("/", "harmonics", "3")),
        ("harmonics a float", set_attr("/", "harmonics", 3.0)),
        ("harmonics an array", set_attr("/", "harmonics", [3, 3])),
        ("format_version newer", set_attr("/", "format_version", FORMAT_VERSION + 1)),
        ("format_version zero", set_attr("/", "format_version", 0)),
        ("format_version a string", set_attr("/", "format_version", "2")),
        ("format another anm file", set_attr("/", "format", "anm-simulation")),
        ("format unknown", set_attr("/", "format", "xyz")),
        ("status unknown", set_attr("/", "status", "bogus")),
        ("status a number", set_attr("/", "status", 1)),
        ("stride zero", set_attr("/", "stride", 0)),
        ("parameter empty", set_attr("/", "parameter", "")),
        ("message a number", set_attr("/", "message", 5)),
        ("complete not 0 or 1", set_attr("special_points", "complete", 7)),
        ("system_yaml invalid YAML", replace("system_yaml", "name: [unclosed\n")),
        ("system_yaml a YAML list", replace("system_yaml", "- a\n- b\n")),
        ("system_yaml without equations", replace("system_yaml", "name: t\n")),
        ("system_yaml not UTF-8", replace("system_yaml", np.bytes_(b"name: \xff\xfe"))),
        ("special point of unknown kind", replace("special_points/kind",
                                                  np.array([b"knot"], dtype="S4"))),
        ("special point on step 99", replace("special_points/step", np.array([99]))),
        ("special point on step -1", replace("events/step", np.array([-1]))),
        ("steps/slots out of range", replace("steps/slots", np.array([0, 99]))),
        ("floquet_method unknown", replace("points/floquet_method",
                                           np.array([b"guess"] * 4, dtype="S9"))),
        ("steps/length negative", replace("steps/length", -np.ones(3))),
        ("steps/s0 NaN", replace("steps/s0", np.full(3, np.nan))),
        ("steps/series of order -1", replace("steps/series", np.zeros((3, 0, 22)))),
        ("points/U with a NaN", replace("points/U", np.full((4, 22), np.nan))),
        ("steps/series with an infinity", replace("steps/series", np.full((3, 21, 22), np.inf))),
    ]


def _byte_damage(good, folder):
    """Files damaged below HDF5: truncated, bytes flipped, empty, text, a folder, another HDF5
    file: (what, path, whether it must be refused)."""
    data = good.read_bytes()
    n = len(data)
    out = []
    for cut in (4, 8, 100, 1000, n // 3, n // 2, n - 1000, n - 1):
        out.append((f"truncated at {cut} of {n} bytes", data[:cut], True))
    rng = np.random.default_rng(22)
    for k in range(10):          # anything may come of these, but no other exception
        b = np.frombuffer(data, dtype=np.uint8).copy()
        at = rng.integers(0, n, size=8 if k % 2 else 64)
        b[at] ^= rng.integers(1, 256, size=len(at)).astype(np.uint8)
        out.append((f"bytes flipped #{k}", b.tobytes(), False))
    out.append(("zero-length file", b"", True))
    out.append(("text file", DUFFING_YAML.encode(), True))
    out.append(("random bytes", rng.integers(0, 256, 4000).astype(np.uint8).tobytes(), True))
    paths = []
    for k, (name, content, refuse) in enumerate(out):
        p = folder / f"bytes{k}.h5"
        p.write_bytes(content)
        paths.append((name, p, refuse))
    d = folder / "a_folder.h5"
    d.mkdir()
    paths.append(("a directory", d, True))
    p = folder / "other.h5"
    with h5py.File(p, "w") as f:
        f["x"] = 1
        f.attrs["format"] = "something else"
    paths.append(("an HDF5 file of another program", p, True))
    paths.append(("a missing file", folder / "missing.h5", True))
    return paths


def damaged(good, folder, essential, values):
    """(what was damaged, path, whether it must be refused) of every damaged version of
    `good`, in the new `folder`: the damage of a dataset's type or shape, of the contents
    `values` and of the `essential` attributes, groups and datasets (those without which there
    is nothing to read) must be refused; an informational part may be missing."""
    folder.mkdir()
    edits, set_attr, replace = _edits(good)
    edits = [(name, edit, not name.endswith(" deleted")
              or any(name.endswith(f"{k} deleted") for k in essential)) for name, edit in edits]
    edits += [(name, edit, True) for name, edit in values(set_attr, replace)]
    out = []
    for k, (name, edit, refuse) in enumerate(edits):
        p = folder / f"{k}.h5"
        shutil.copy(good, p)
        with h5py.File(p, "r+") as f:
            edit(f)
        out.append((name, p, refuse))
    return out + _byte_damage(good, folder)


# -- what must hold for each -------------------------------------------------------------------

# a branch cannot be rebuilt without these
ESSENTIAL = (":format", ":format_version", ":harmonics", ":variables", ":parameter", ":status",
             "group points", "group steps", " system_yaml", " points/U", " steps/series",
             " steps/length", " steps/s0", " steps/corrected", " steps/residual")


def _consistent(b):
    """A loaded branch whose parts agree: points, steps, stability and special points."""
    W = len(b.variables) * (2 * b.H + 1) + 1
    P = len(b)
    assert b.points.shape == (P, W) and len(b.steps) == P - 1 and b.s.shape == (P,)
    for st in b.steps:
        assert st.full_series.shape[1] == W and st.evaluate(st.length).shape == (W,)
    assert b.floquet is None or (len(b.floquet) == P and len({len(q.multipliers)
                                                              for q in b.floquet}) == 1)
    for p in (b.special or []) + (b.events or []):
        assert p.U.shape == (W,) and 0 <= p.step < max(len(b.steps), 1)
    s, U = b.dense(4)
    assert U.shape == (len(s), W)
    for v in b.variables:
        assert b.amplitude(v).shape == (P,)
        assert b.amplitude(v, b.H).shape == (P,)


def _read(name, path, refuse, reader=anm.load):
    """The message of the InputError `reader` raises on `path` (it names the file, on one line),
    else what it read (if `refuse`: a failure)."""
    try:
        out = reader(path)
    except anm.InputError as err:
        text = str(err)
        assert str(path) in text and "\n" not in text, (name, text)
        return text
    assert not refuse, f"{name}: read without complaint"
    return out


@pytest.fixture(scope="module")
def branch_cases(good, folder):
    cases = damaged(good, folder / "b", ESSENTIAL, _branch_values)
    assert len(cases) > 200
    return cases


@pytest.fixture(scope="module")
def branch_said(branch_cases):
    """What anm.load makes of every damaged file (each read once)."""
    return {name: _read(name, path, refuse) for name, path, refuse in branch_cases}


def test_every_damaged_branch_file_is_refused_or_consistent(branch_cases, branch_said, good):
    P = len(anm.load(good))
    loaded = [name for name, out in branch_said.items() if not isinstance(out, str)]
    for name in loaded:
        _consistent(branch_said[name])
        if "flipped" not in name:               # the points are read whatever else is missing
            assert len(branch_said[name]) == P, name
    # the informational parts may be missing: not needed to rebuild the branch
    for name in ("attribute /:anm_version deleted", "attribute /:layout deleted",
                 "attribute stats:solver deleted", "dataset settings_json deleted",
                 "dataset points/param deleted", "group events deleted"):
        assert name in loaded, f"{name}: refused"
    assert len(loaded) > 20 and len(branch_said) - len(loaded) > 150


def test_the_messages_say_what_is_wrong(branch_said):
    said = branch_said
    expect = {
        "truncated at 1000": "truncated HDF5 file (1000 of",
        "zero-length file": "empty file",
        "text file": "not an HDF5 file (it is a text file",
        "a directory": "is a directory",
        "a missing file": "no such file",
        "an HDF5 file of another program": "not an anm branch file",
        "format another anm file": "it is a time simulation",
        "dataset points/U one entry short": "points/U holds 3 points and steps/length 3 steps",
        "dataset steps/length one entry short": "points/U holds 4 points and steps/length 2",
        "dataset steps/s0 one entry short": "steps/s0 has shape (2,) where (3,) is expected",
        "dataset points/U of wrong shape": "points/U has shape (4, 22, 2) where (any, 22)",
        "dataset points/U of wrong dtype": "points/U holds strings where real or integer",
        "group in place of dataset points/U": "points/U is a group where a dataset is",
        "dataset in place of group steps": "steps is a dataset where a group is",
        "dataset steps/series deleted": "dataset steps/series is missing",
        "attribute /:harmonics deleted": "attribute `harmonics` is missing",
        "harmonics negative": "`harmonics` is -1 where a positive integer",
        "harmonics one more": "where (any, 28) is expected (size n (2H + 1) + 1 = 28",
        "variables not JSON": "attribute `variables` is not JSON",
        "variables a JSON mapping": "a JSON list of distinct names is expected",
        "status unknown": "unknown branch status 'bogus'",
        "system_yaml invalid YAML": "dataset system_yaml, line 2 (the system's YAML) is not a "
                                    "valid system: YAML syntax error",
        "system_yaml without equations": "is not a valid system: missing required key "
                                         "`equations`",
        "special point of unknown kind": "'knot', not a kind of special point",
        "points/U with a NaN": "dataset points/U holds NaN or infinite values",
        "format_version newer": f"anm branch file of format version {FORMAT_VERSION + 1}",
    }
    for key, words in expect.items():
        hits = [n for n in said if n.startswith(key)]
        assert hits, key
        for n in hits:
            assert isinstance(said[n], str) and words in said[n], (n, said[n])
    newer = said["format_version newer"]
    assert "upgrade anm" in newer and f"versions 1 to {FORMAT_VERSION}" in newer
    # damage inside the file is said to be damage
    for n in ("dataset points/U one entry short", "harmonics negative", "variables not JSON"):
        assert "damaged anm branch file: " in said[n]


def _heap_objects(data: bytes):
    """(offset, index, size) of the objects of the first global heap collection of a file."""
    at = data.find(b"GCOL\x01\x00\x00\x00")
    end = at + int.from_bytes(data[at + 8:at + 16], "little")
    out, p = [], at + 16
    while p + 16 <= end:
        index, size = int.from_bytes(data[p:p + 2], "little"), int.from_bytes(
            data[p + 8:p + 16], "little")
        out.append((p, index, size))
        if index == 0:
            break
        p += 16 + (size + 7) // 8 * 8
    return out


@pytest.mark.parametrize("what", ["free space of size 0", "a string of size 2**40"])
def test_a_damaged_string_heap_is_refused_not_looped_on(good, folder, what):
    # libhdf5 walks a heap collection by its objects' sizes: with the free space's size 0 it
    # looped forever reading any string of the file (found by flipping bytes)
    from anm.io import _global_heaps

    data = bytearray(good.read_bytes())
    objects = _heap_objects(bytes(data))
    assert objects[-1][1] == 0 and len(objects) > 5
    p = objects[-1][0] if "free" in what else objects[0][0]
    data[p + 8:p + 16] = (0 if "free" in what else 2**40).to_bytes(8, "little")
    path = folder / "heap.h5"
    path.write_bytes(bytes(data))
    assert _global_heaps(path)                  # (checked first: anm.load would hang)
    with pytest.raises(anm.InputError, match=re.escape(str(path)) + ": damaged HDF5 file: "
                       "the global heap .* does not fit in it; write it again"):
        anm.load(path)
    assert _global_heaps(good) is None


def test_a_damaged_string_type_is_refused_not_crashed_on(good_sim, folder):
    # a variable-length string attribute whose type field was damaged (string -> 15) crashed
    # libhdf5 when read (found by flipping bytes)
    data = bytearray(good_sim.read_bytes())
    at = data.find(b"kind\x00")
    vlen = data.find(b"\x19\x01", at)          # version 1, variable length; 1: a string
    assert 0 < vlen - at < 24
    data[vlen + 1] = 0x8F
    path = folder / "vlen.h5"
    path.write_bytes(bytes(data))
    with pytest.raises(anm.InputError, match="attribute `kind` is of an unexpected HDF5 type"):
        load_simulation(path)


def test_a_stored_system_is_checked_where_it_is_built(good, folder):
    # a loaded branch compiles nothing: a stored system with a wrong equation loads, and the
    # error naming the file comes where the problem is built (stability, switching)
    p = folder / "wrong_equation.h5"
    shutil.copy(good, p)
    with h5py.File(p, "r+") as f:
        text = f["system_yaml"][()].decode()
        assert "- x*x" in text
        del f["system_yaml"]
        f["system_yaml"] = text.replace("- x*x", "- y*x")
    b = anm.load(p)
    _consistent(b)
    b.floquet = b.special = None
    with pytest.raises(anm.InputError, match=re.escape(f"{p}#system_yaml") + ".*unknown name 'y'"):
        b.stability()


def test_a_branch_in_a_group_and_the_last_line_of_defence(good, folder, monkeypatch):
    # read_branch reads the runs of a study from their groups: the same checks, the run named
    from anm.io import read_branch, write_branch

    b = anm.load(good)
    p = folder / "study_like.h5"
    with h5py.File(p, "w") as f:
        write_branch(f.create_group("runs/r1"), b, {})
        del f["runs/r1/steps/s0"]
    with h5py.File(p) as f:
        with pytest.raises(anm.InputError, match=re.escape(f"{p}#r1: damaged anm branch file: "
                                                           "dataset steps/s0 is missing")):
            read_branch(f["runs/r1"], f"{p}#r1")

    def fail(*args, **kwargs):
        raise RuntimeError("something unforeseen")

    monkeypatch.setattr(anm.System, "from_yaml_text", fail)
    with h5py.File(good) as f:
        with pytest.raises(anm.InputError, match="damaged anm branch file: reading it failed "
                                                 r"\(RuntimeError: something unforeseen\)"):
            read_branch(f, good)


def test_older_formats_still_load(good, folder):
    p = folder / "v1.h5"
    shutil.copy(good, p)
    with h5py.File(p, "r+") as f:
        f.attrs["format_version"] = 1
    assert len(anm.load(p)) == len(anm.load(good))
    for name in ("duffing_format1_plain.h5", "duffing_format1_stability.h5"):
        _consistent(anm.load(SYSTEMS.parent / "tests" / "data" / name))


def _content(*arrays) -> str:
    """A digest of what a diagram is drawn from (files read alike are drawn once)."""
    h = hashlib.sha1()
    for a in arrays:
        h.update(repr(a).encode() if a is None or isinstance(a, (str, bool)) else
                 np.ascontiguousarray(a).tobytes())
    return h.hexdigest()


def _drawn_from(b) -> str:
    pts = lambda ps: None if ps is None else np.array([p.U for p in ps])  # noqa: E731
    return _content(b.points, *[st.full_series for st in b.steps], b.s,
                    None if b.floquet is None else b.stable, pts(b.special), pts(b.events))


def test_cli_plot_and_continue_on_damaged_files(branch_cases, branch_said, folder, capsys):
    png = folder / "cli.png"
    drawn = set()
    for name, path, _ in branch_cases:
        refused = isinstance(branch_said[name], str)
        if not refused:
            key = _drawn_from(branch_said[name])
            if key in drawn:
                continue
            drawn.add(key)
        capsys.readouterr()
        rc = main(["plot", str(path), "-o", str(png)])
        err = capsys.readouterr().err
        assert "internal error" not in err, (name, err)
        if not refused:
            assert rc == 0, (name, err)
            continue
        assert rc == 2 and err.startswith("anm: error: ") and str(path) in err, (name, err)
        assert err.count("\n") == 1, err
        rc = main(["continue", "--from", str(path), "--point", "1", "-o",
                   str(folder / "c.h5"), "--no-plot", "--no-progress"])
        err = capsys.readouterr().err
        assert rc == 2 and str(path) in err and "internal error" not in err, (name, err)
    # a file that loads: its one special point is a fold, where no other branch crosses
    name = "attribute /:layout deleted"
    path = next(p for n, p, _ in branch_cases if n == name)
    rc = main(["continue", "--from", str(path), "--point", "1", "-o",
               str(folder / "c.h5"), "--no-plot", "--no-progress"])
    assert rc == 2 and "cannot switch branches at a" in capsys.readouterr().err


# -- simulation files ----------------------------------------------------------------------------

def _sim_values(set_attr, replace):
    return [
        ("kind unknown", set_attr("/", "kind", "sweep-sideways")),
        ("variables not JSON", set_attr("/", "variables", "[x")),
        ("format_version newer", set_attr("/", "format_version", 2)),
        ("format a branch", set_attr("/", "format", "anm-branch")),
    ]


SIM_ESSENTIAL = (":format", ":kind", ":variables", ":parameter", "group points",
                 "group points/peak", " points/value", " points/peak/x", " points/peak/v",
                 " points/peak/r")


def test_damaged_simulation_files(good, good_sim, folder, capsys):
    cases = damaged(good_sim, folder / "s", SIM_ESSENTIAL, _sim_values)
    assert len(cases) > 80
    png = folder / "sim.png"
    loaded, drawn = [], set()
    for name, path, refuse in cases:
        out = _read(name, path, refuse, load_simulation)
        if not isinstance(out, str):
            loaded.append(name)
            assert out["points/value"].shape == out["points/peak/x"].shape
            key = _content(out["kind"], out["points/value"], out["points/peak/x"])
            if key in drawn:
                continue
            drawn.add(key)
        capsys.readouterr()
        rc = main(["plot", str(good), "--overlay", str(path), "-o", str(png)])
        err = capsys.readouterr().err
        assert "internal error" not in err, (name, err)
        if isinstance(out, str):
            assert rc == 2 and str(path) in err and err.count("\n") == 1, (name, err)
        else:
            assert rc == 0, (name, err)
    assert "dataset points/period_Y deleted" in loaded and "group points/rms deleted" in loaded
    said = {name: _read(name, path, refuse, load_simulation) for name, path, refuse in cases
            if name.startswith(("truncated at 1000", "format_version newer", "format a branch",
                                "dataset points/value one entry short"))}
    assert "truncated HDF5 file" in said[next(n for n in said if n.startswith("truncated"))]
    assert "upgrade anm" in said["format_version newer"]
    assert "not an anm simulation file" in said["format a branch"]
    assert "has shape (4,) where (3,) is expected (one per entry of points/value: 3)" in \
        said["dataset points/value one entry short"]
    # and a branch given where a simulation is expected, and the other way round
    with pytest.raises(anm.InputError, match="not an anm simulation file.*'anm-branch'"):
        load_simulation(good)
    with pytest.raises(anm.InputError, match="not an anm branch file.*it is a time simulation"):
        anm.load(good_sim)


def test_damaged_ramp_files(good, folder, capsys):
    from anm.timeint import Ramp

    b = anm.load(good)
    T, M = 40, 7
    r = Ramp(parameter="omega", names=("x", "v"), t=np.linspace(0, 10, T),
             Y=np.zeros((T, 2)), param=np.linspace(1.0, 1.2, T), phase=np.linspace(0, 9, T),
             order_param=np.linspace(1.0, 1.2, M),
             orders={k: {"x": np.full(M, 0.1 * k), "v": np.full(M, 0.2 * k)} for k in (1, 2)})
    path = folder / "ramp.h5"
    save_simulation(path, b.system, "ramp", r)
    assert load_simulation(path)["orders/order_2/v"].shape == (M,)
    edits, _, replace = _edits(path)
    cases = []
    for k, (name, edit) in enumerate(edits + [
            ("an order without its number", replace("orders/order_x/x", np.zeros(M))),
            ("an order of an unknown variable", replace("orders/order_1/y", np.zeros(M)))]):
        p = folder / f"ramp{k}.h5"
        shutil.copy(path, p)
        with h5py.File(p, "r+") as f:
            edit(f)
        cases.append((name, p, not name.endswith(" deleted") or any(
            name.endswith(f"{e} deleted") for e in (":format", ":kind", ":variables",
                                                   ":parameter", " order_param", "orders"))))
    drawn = set()
    for name, p, refuse in cases:
        out = _read(name, p, refuse, load_simulation)
        if not isinstance(out, str):
            key = _content(*[out.get(f"orders/order_{k}/x") for k in (1, 2)],
                           out.get("order_param"))
            if key in drawn:
                continue
            drawn.add(key)
        rc = main(["plot", str(good), "--overlay", str(p), "-o", str(folder / "ramp.png")])
        err = capsys.readouterr().err
        assert rc == (2 if isinstance(out, str) else 0) and "internal error" not in err, \
            (name, err)
    assert sum(isinstance(_read(n, p, r, load_simulation), str) for n, p, r in cases) > 30


def test_a_simulation_of_another_system_is_not_overlaid(good, good_sim, folder, capsys):
    p = folder / "other_sim.h5"
    shutil.copy(good_sim, p)
    with h5py.File(p, "r+") as f:
        f.attrs["variables"] = json.dumps(["y"])
        f.move("points/peak/x", "points/peak/y")
        for k in ("v", "r"):
            del f[f"points/peak/{k}"]
    rc = main(["plot", str(good), "--overlay", str(p), "-o", str(folder / "o.png")])
    err = capsys.readouterr().err
    assert rc == 2 and str(p) in err and "no unknown 'x'" in err, err


# -- the arguments of anm plot -------------------------------------------------------------------

@pytest.mark.parametrize("args, words", [
    (["--var", "nope"], ["--var 'nope' is not an unknown", "its unknowns: x, v, r"]),
    (["--var", "vv"], ["did you mean 'v'?"]),
    (["--harmonic", "-1"], ["--harmonic -1", "harmonics 0 to H = 3"]),
    (["--harmonic", "1000"], ["--harmonic 1000", "harmonics 0 to H = 3"]),
    (["-o", "{d}/x.xyz"], ["unknown image type '.xyz'", ".png", ".svg", ".pdf"]),
    (["-o", "{d}/x"], ["no image type", ".png"]),
    (["-o", "{d}"], ["is a directory"]),
])
def test_plot_arguments(good, folder, capsys, args, words):
    args = [a.format(d=folder) for a in args]
    before = sorted(folder.iterdir())
    assert main(["plot", str(good), *args]) == 2
    err = capsys.readouterr().err
    assert err.startswith("anm: error: ") and err.count("\n") == 1, err
    for w in words:
        assert w in err, err
    assert sorted(folder.iterdir()) == before        # refused before drawing anything


def test_plot_into_a_missing_folder_creates_it(good, folder, capsys):
    png = folder / "new" / "sub" / "b.png"
    assert main(["plot", str(good), "-o", str(png), "--harmonic", "3", "--var", "v"]) == 0
    assert png.read_bytes()[:4] == b"\x89PNG" and str(png) in capsys.readouterr().out
