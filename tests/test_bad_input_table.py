"""Bad and hostile input, table-driven: each case must end with a non-zero exit (CLI) or a
GeardynInputError (API), one line naming the field, the value and the rule, no
traceback, and not one file of the working folder created, changed or deleted.

The CLI runs in this process (geardyn.cli.main, as the `geardyn` script does); a few
cases run it as a subprocess too. Every case starts from the same working folder
(WORKDIR: the user's own files next to a geardyn output) and ends with its sha256 tree
unchanged.
"""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys

import numpy as np
import pytest

import geardyn
from geardyn import GeardynInputError

TRAIN = """\
name = "pinion-wheel"
description = "two gears"
nominal_length = 1e-5

[assumptions]
bearings = "isotropic"

[[gears]]
name = "p"
mass = 2.0
inertia = 0.004
base_radius = 0.04
role = "input"
torque = 40.0
bearing = { stiffness = 1e8, damping_ratio = 0.05, clearance = 1e-5 }

[[gears]]
name = "w"
mass = 4.0
inertia = 0.02
base_radius = 0.08
torque = 80.0
bearing = { rigid = false, stiffness = 1e8, damping_ratio = 0.05, clearance = 1e-5 }

[[meshes]]
name = "pw"
gears = ["p", "w"]
mean_stiffness = 3e8
stiffness_variation = 0.1
damping_ratio = 0.05
backlash = 1e-5
te_amplitude = 2e-6
geometry = { line_of_centres_deg = 0.0, gear_a_rotation = "ccw" }
"""


def make_workdir(root):
    """The user's folder: own files and folders with geardyn-like names, and one geardyn output."""
    (root / "d.zarr").mkdir()
    (root / "d.zarr" / "notes.txt").write_text("my notes")
    (root / "keep.zarr").mkdir()
    (root / "keep.zarr" / ".zattrs").write_text('{"mine": true}')
    (root / "keep.nc").write_text("not a netcdf file, the user's")
    (root / "adir.nc").mkdir()
    (root / "adir.png").mkdir()
    (root / "afile").write_text("a plain file")
    (root / "userdir").mkdir()
    (root / "userdir" / "thesis.tex").write_text("\\documentclass{article}")
    (root / "out.png").write_bytes(b"\x89PNG\r\n\x1a\n the user's own")
    (root / "fig_motion_12.png").write_bytes(b"\x89PNG\r\n\x1a\n the user's figure")
    (root / "binary.toml").write_bytes(bytes(range(256)) * 4)
    (root / "train.toml").write_text(TRAIN)
    import xarray as xr

    from geardyn.io import write_dataset

    write_dataset(xr.Dataset({"a": (("x",), np.arange(3.0))}), root / "old.nc")   # geardyn's own output


def tree(root) -> dict[str, str]:
    out = {}
    for base, dirs, files in os.walk(root):
        for d in dirs:
            out[os.path.relpath(os.path.join(base, d), root) + "/"] = "dir"
        for name in files:
            full = os.path.join(base, name)
            with open(full, "rb") as fh:
                out[os.path.relpath(full, root)] = hashlib.sha256(fh.read()).hexdigest()
    return out


SINGLE = ["--system", "single-pair"]
MAP = ["map", "--x-range", "0.5", "1.5", "2", "--y-range", "0", "1", "2", "-q"]
BIF = ["bifurcation", *SINGLE, "--num", "2", "-q"]
SIM = ["simulate", *SINGLE, "--transient", "1", "--periods", "1"]


def toml(old, new):
    assert old in TRAIN, old
    return ("bad.toml", TRAIN.replace(old, new, 1))


#: (id, command line, [texts the one-line message must contain], optional (file name, text) to add first)
CLI_CASES = [
    # ------------------------------------------------ outputs: never lose results, never delete user files
    ("simulate -o over a user folder", [*SIM, "-o", "d.zarr"], ["--output", "d.zarr", "not written by geardyn"]),
    ("simulate -o over a user folder --overwrite", [*SIM, "-o", "d.zarr", "--overwrite"],
     ["--output", "d.zarr", "not written by geardyn"]),
    ("bifurcation -o over a user folder", [*BIF, "-o", "keep.zarr"], ["--output", "keep.zarr", "not written by geardyn"]),
    ("bifurcation -o over a user folder --overwrite", [*BIF, "-o", "keep.zarr", "--overwrite"],
     ["--output", "keep.zarr", "not written by geardyn"]),
    ("-o a directory", [*SIM, "-o", "adir.nc"], ["--output", "adir.nc", "is a directory"]),
    ("-o under a file", [*SIM, "-o", "afile/out.nc"], ["--output", "afile/out.nc", "is a file, not a folder"]),
    ("-o unwritable", [*SIM, "-o", "/sys/geardyn-out.nc"], ["--output", "/sys/geardyn-out.nc", "not writable"]),
    ("-o over a user's .nc", [*SIM, "-o", "keep.nc"], ["--output", "keep.nc", "not written by geardyn"]),
    ("-o over a user's .nc --overwrite", [*SIM, "-o", "keep.nc", "--overwrite"], ["keep.nc", "not written by geardyn"]),
    ("-o over geardyn's output without --overwrite", [*SIM, "-o", "old.nc"], ["--output", "old.nc", "--overwrite"]),
    ("-o bad suffix", [*SIM, "-o", "out.csv"], ["--output", "out.csv", "file suffix must be .nc or .zarr"]),
    ("bifurcation -o under a file", [*BIF, "-o", "afile/x.zarr"], ["--output", "afile", "not a folder"]),
    ("--plot unwritable", [*SIM, "--plot", "/sys/geardyn.png"], ["--plot", "/sys/geardyn.png", "not writable"]),
    ("--plot a directory", [*SIM, "--plot", "adir.png"], ["--plot", "adir.png", "is a directory"]),
    ("--plot over a user's figure", [*SIM, "--plot", "out.png", "--overwrite"], ["--plot", "out.png", "not written by"]),
    ("--plot bad suffix", [*SIM, "--plot", "out.gif"], ["--plot", "out.gif", ".png"]),
    ("bifurcation --plot bad suffix", [*BIF, "--plot", "fig.gif"], ["--plot", "fig.gif", ".png"]),
    ("bifurcation --plot under a file", [*BIF, "--plot", "afile/fig.png"], ["--plot", "afile", "not a folder"]),
    ("map -o over a user folder", [*MAP, "-o", "keep.zarr"], ["--output", "keep.zarr", "not written by geardyn"]),
    ("map -o over a user folder --overwrite", [*MAP, "-o", "keep.zarr", "--overwrite"], ["keep.zarr", "not written"]),
    ("map -o over a user folder --resume", [*MAP, "-o", "keep.zarr", "--resume"], ["keep.zarr", "not written"]),
    ("map -o a file", [*MAP, "-o", "afile.zarr"], None, ("afile.zarr", "x")),
    ("map -o under a file", [*MAP, "-o", "afile/m.zarr"], ["--output", "afile/m.zarr", "not a folder"]),
    ("map -o bad suffix", [*MAP, "-o", "m.nc"], ["--output", "m.nc", ".zarr"]),
    ("map --netcdf a directory", [*MAP, "-o", "m.zarr", "--netcdf", "adir.nc"], ["--netcdf", "adir.nc", "directory"]),
    ("map --netcdf over a user's file", [*MAP, "-o", "m.zarr", "--netcdf", "keep.nc"], ["--netcdf", "keep.nc", "not written"]),
    ("map --netcdf over geardyn's file", [*MAP, "-o", "m.zarr", "--netcdf", "old.nc"], ["--netcdf", "old.nc", "--overwrite"]),
    ("map --netcdf unwritable", [*MAP, "-o", "m.zarr", "--netcdf", "/sys/m.nc"], ["--netcdf", "/sys/m.nc", "not writable"]),
    ("map --netcdf under a file", [*MAP, "-o", "m.zarr", "--netcdf", "afile/m.nc"], ["--netcdf", "not a folder"]),
    ("map --netcdf bad suffix", [*MAP, "-o", "m.zarr", "--netcdf", "m.txt"], ["--netcdf", "m.txt", ".nc"]),
    ("map --plot over a user's figure", [*MAP, "-o", "m.zarr", "--plot", "fig.png", "--system", "locomotive"],
     ["--plot", "fig_motion_12.png", "not written by geardyn"]),
    ("map --plot unwritable", [*MAP, "-o", "m.zarr", "--plot", "/sys/fig.png"], ["--plot", "/sys/fig_", "not writable"]),
    ("reproduce --out a file", ["reproduce", "--out", "afile", "--resolution", "tiny"], ["--out", "afile", "is a file"]),
    ("reproduce --out a user folder", ["reproduce", "--out", "userdir", "--resolution", "tiny"],
     ["--out", "userdir", "not written by geardyn"]),
    ("reproduce --out under a file", ["reproduce", "--out", "afile/rep", "--resolution", "tiny"], ["--out", "not a folder"]),
    ("reproduce --jobs 0", ["reproduce", "--out", "rep", "--resolution", "tiny", "--jobs", "0"],
     ["--jobs", "0", "must be >= 1"]),
    ("reproduce --jobs not a number", ["reproduce", "--out", "rep", "--resolution", "tiny", "--jobs", "two"],
     ["--jobs", "'two'", "valid integer"]),
    ("map --verify a missing store", ["map", "--verify", "nothere.zarr"], ["store", "nothere.zarr", "does not exist"]),
    ("map --verify a user folder", ["map", "--verify", "keep.zarr"], ["store", "keep.zarr", "not a"]),
    # ------------------------------------------------ conflicting settings
    ("--set of the swept map axis", [*MAP, "-o", "m.zarr", "--system", "locomotive", "--set", "b_n2=0.3"],
     ["--set b_n2", "conflicts with --y (b)", "same coefficients"]),
    ("--set of the map x axis", [*MAP, "-o", "m.zarr", "--set", "omega=0.3"], ["--set omega", "conflicts with --x"]),
    ("--set of the swept bifurcation parameter", [*BIF, "--param", "b", "--set", "b=0.3"],
     ["--set b", "conflicts with --param (b)", "given twice"]),
    ("--set alias under a swept one", [*BIF, "--param", "b_n2", "--set", "b=0.3", "--system", "locomotive"],
     ["--set b", "conflicts with --param (b_n2)"]),
    ("--omega and --set omega", [*SIM, "--omega", "1.0", "--set", "omega=2"], ["--set omega", "conflicts with --omega"]),
    ("--set twice", ["info", "--set", "b=0.3", "--set", "b=0.4"], ["--set b", "'0.4'", "given twice"]),
    ("--set alias and member", ["info", "--set", "b=0.3", "--set", "b_n2=0.1"], ["--set b_n2", "same coefficients"]),
    ("map --x equals --y", [*MAP, "-o", "m.zarr", "--x", "b", "--y", "b", "--x-range", "0", "1", "2"], ["--y", "'b'"]),
    # ------------------------------------------------ strict gear-train files
    ("rigid as the string false", ["info", "bad.toml"], ["gear w.bearing.rigid", "'false'", "TOML boolean"],
     toml("rigid = false", 'rigid = "false"')),
    ("rigid as the string yes", ["info", "bad.toml"], ["gear w.bearing.rigid", "'yes'", "TOML boolean"],
     toml("rigid = false", 'rigid = "yes"')),
    ("rigid as 1", ["info", "bad.toml"], ["gear w.bearing.rigid", "1", "TOML boolean"], toml("rigid = false", "rigid = 1")),
    ("name as a number", ["info", "bad.toml"], ["name", "42", "must be a string"],
     toml('name = "pinion-wheel"', "name = 42")),
    ("description as a list", ["info", "bad.toml"], ["description", "['a', 'b']", "must be a string"],
     toml('description = "two gears"', 'description = ["a", "b"]')),
    ("assumption as a list", ["info", "bad.toml"], ["assumptions.bearings", "['x']", "must be a string"],
     toml('bearings = "isotropic"', 'bearings = ["x"]')),
    ("assumption as a number", ["info", "bad.toml"], ["assumptions.bearings", "3", "must be a string"],
     toml('bearings = "isotropic"', "bearings = 3")),
    ("gear name as a number", ["info", "bad.toml"], ["gears[0].name", "7", "must be a string"],
     toml('name = "p"', "name = 7")),
    ("role as a boolean", ["info", "bad.toml"], ["role", "True", "must be a string"], toml('role = "input"', "role = true")),
    ("role unknown", ["info", "bad.toml"], ["role", "'driver'", "input"], toml('role = "input"', 'role = "driver"')),
    ("mesh gears as numbers", ["info", "bad.toml"], ["mesh pw.gears", "[1, 2]", "strings"],
     toml('gears = ["p", "w"]', "gears = [1, 2]")),
    ("mesh name as a table", ["info", "bad.toml"], ["meshes[0].name", "must be a string"],
     toml('name = "pw"', "name = { a = 1 }")),
    ("mesh key as a number", ["info", "bad.toml"], ["meshes[0].key", "5", "must be a string"],
     toml('name = "pw"', 'name = "pw"\nkey = 5')),
    ("rotation as a number", ["info", "bad.toml"], ["gear_a_rotation", "1", "must be a string"],
     toml('gear_a_rotation = "ccw"', "gear_a_rotation = 1")),
    ("mass as a boolean", ["info", "bad.toml"], ["gear p.mass", "True", "must be a number"],
     toml("mass = 2.0", "mass = true")),
    ("dimensionless value as a boolean", ["info", "bad.toml"], ["dimensionless.b", "True", "must be a number"],
     ("bad.toml", TRAIN + "\n[dimensionless]\nb = true\n")),
    ("reference_mesh as a number", ["info", "bad.toml"], ["reference_mesh", "12", "must be a string"],
     toml('nominal_length = 1e-5', "nominal_length = 1e-5\nreference_mesh = 12")),
    ("a binary file as a gear train", ["info", "binary.toml"], ["binary.toml", "not a text file", "UTF-8"]),
    ("a directory as a gear train", ["info", "userdir"], ["userdir"]),
    ("binary file in simulate", [*SIM[:1], "--system", "binary.toml"], ["binary.toml", "not a text file"]),
    # ------------------------------------------------ Dask addresses
    ("--scheduler notanaddress", [*MAP, "-o", "m.zarr", "--scheduler", "notanaddress"],
     ["--scheduler", "'notanaddress'", "tcp://HOST:PORT"]),
    ("--scheduler bad octets and port", [*MAP, "-o", "m.zarr", "--scheduler", "tcp://300.1.1.1:x"],
     ["--scheduler", "'tcp://300.1.1.1:x'", "tcp://HOST:PORT"]),
    ("--scheduler port out of range", [*BIF, "--scheduler", "tcp://127.0.0.1:99999"], ["--scheduler", "99999", "1-65535"]),
    ("--scheduler unknown protocol", [*BIF, "--scheduler", "udp://127.0.0.1:8786"], ["--scheduler", "protocol"]),
    ("--scheduler bad host", [*BIF, "--scheduler", "tcp://300.1.1.1:8786"], ["--scheduler", "'300.1.1.1'", "not a host"]),
    # ------------------------------------------------ sizes
    ("bifurcation --num 1e9", [*BIF[:-3], "--num", "1000000000"], ["--num", "1000000000", "memory", "limit"]),
    ("map with 1e9 columns", ["map", "--x-range", "0.1", "3.1", "1000000000", "-o", "m.zarr"],
     ["--x-range/--y-range", "1000000000 x 31", "memory"]),
    ("map with 1e8 rows", ["map", "--y-range", "0", "1", "100000000", "-o", "m.zarr"], ["301 x 100000000", "memory"]),
    ("simulate --periods 1e8", [*SIM[:3], "--periods", "100000000"], ["--periods", "100000000", "memory", "limit"]),
    # ------------------------------------------------ numbers and ranges
    ("bifurcation --stop inf", [*BIF, "--stop", "inf"], ["--stop", "inf", "finite"]),
    ("bifurcation --start nan", [*BIF, "--start", "nan"], ["--start", "nan", "finite"]),
    ("map --x-range to inf", ["map", "--x-range", "0.1", "inf", "3", "-o", "m.zarr"], ["--x-range STOP", "inf", "finite"]),
    ("--transient-max -1 blames itself", [*BIF, "--transient-max", "-1"], ["--transient-max", "-1", ">= 1"]),
    ("map --transient-max -1 blames itself", [*MAP, "-o", "m.zarr", "--transient-max", "-1"], ["--transient-max", "-1"]),
    ("map --chunk 0", [*MAP, "-o", "m.zarr", "--chunk", "0"], ["--chunk", "0", ">= 1"]),
    ("map --samples 0", [*MAP, "-o", "m.zarr", "--samples", "0"], ["--samples", "0", ">= 1"]),
    ("map --y-range NUM 0", ["map", "--y-range", "0", "1", "0", "-o", "m.zarr"], ["--y-range", "NUM must be >= 1"]),
    ("bifurcation --threads 0", [*BIF, "--threads", "0"], ["--threads", "0", ">= 1"]),
    ("bifurcation --workers 0", [*BIF, "--workers", "0"], ["--workers", "0", ">= 1"]),
    ("map two executors", [*MAP, "-o", "m.zarr", "--threads", "1", "--workers", "1"], ["choose one executor"]),
    ("--num not a number", [*BIF, "--num", "many"], ["--num", "many", "geardyn --help"]),
    ("unknown option", [*SIM, "--colour", "red"], ["--colour", "geardyn --help"]),
    ("simulate --omega nan", [*SIM, "--omega", "nan"], ["omega", "nan", "finite"]),
    ("continue -o under a file", ["continue", *SINGLE, "--start", "0.5", "--stop", "0.6", "-o", "afile/b.nc"],
     ["--output", "not a folder"]),
    ("continue -o over a user's file", ["continue", *SINGLE, "--start", "0.5", "--stop", "0.6", "-o", "keep.nc"],
     ["--output", "keep.nc", "not written by geardyn"]),
    ("continue -o over geardyn's file without --overwrite",
     ["continue", *SINGLE, "--start", "0.5", "--stop", "0.6", "-o", "old.nc"], ["--output", "old.nc", "--overwrite"]),
    ("continue --set of the continued parameter", ["continue", *SINGLE, "--start", "0.5", "--stop", "0.6", "--set",
                                                   "omega=1"], ["--set omega", "conflicts with --param"]),
]

def _reproduce(system, out, **kwargs):
    from geardyn.report.reproduce import reproduce

    return reproduce(system, out, "tiny", **kwargs)


#: (id, call(system, workdir), field, [texts in the message])
API_CASES = [
    ("simulate(None)", lambda s, w: geardyn.simulate(None, 1.0), "system", ["None", "DimensionlessSystem"]),
    ("simulate(42)", lambda s, w: geardyn.simulate(42, 1.0), "system", ["42", "preset name"]),
    ("simulate unknown preset", lambda s, w: geardyn.simulate("no-such-preset", 1.0), "system", ["neither a preset"]),
    ("simulate omega as a string", lambda s, w: geardyn.simulate(s, "fast"), "omega", ["'fast'", "number"]),
    ("simulate omega as a boolean", lambda s, w: geardyn.simulate(s, True), "omega", ["True", "boolean"]),
    ("simulate rtol negative", lambda s, w: geardyn.simulate(s, 1.0, method="dopri5", rtol=-1.0), "rtol",
     ["-1.0", "positive"]),
    ("simulate form unknown", lambda s, w: geardyn.simulate(s, 1.0, form="half"), "form", ["'half'"]),
    ("simulate periods as a float", lambda s, w: geardyn.simulate(s, 1.0, periods=2.5), "periods", ["2.5"]),
    ("simulate periods huge", lambda s, w: geardyn.simulate(s, 1.0, periods=10**9), "periods", ["memory"]),
    ("reproduce(jobs=0)", lambda s, w: _reproduce(s, w / "rep", jobs=0), "jobs", ["0", "must be >= 1"]),
    ("reproduce(jobs=1.5)", lambda s, w: _reproduce(s, w / "rep", jobs=1.5), "jobs", ["1.5", "integer"]),
    ("with_params(b=True)", lambda s, w: s.with_params(b=True), "b", ["True", "boolean"]),
    ("with_params(omega='1')", lambda s, w: s.with_params(omega="1"), "omega", ["'1'", "number"]),
    ("load(42)", lambda s, w: geardyn.load(42), "system", ["42", "preset"]),
    ("load(None)", lambda s, w: geardyn.load(None), "system", ["None"]),
    ("load(binary file)", lambda s, w: geardyn.load(w / "binary.toml"), "binary.toml", ["not a text file"]),
    ("bifurcation config as a string", lambda s, w: geardyn.bifurcation(s, "omega", [0.5], config="fast"), "config",
     ["str", "SolverOptions"]),
    ("bifurcation system None", lambda s, w: geardyn.bifurcation(None, "omega", [0.5]), "system", ["None"]),
    ("bifurcation parameter not a string", lambda s, w: geardyn.bifurcation(s, 3, [0.5]), "parameter", ["3", "string"]),
    ("bifurcation values not numbers", lambda s, w: geardyn.bifurcation(s, "omega", ["a", "b"]), "omega", ["numbers"]),
    ("bifurcation progress not callable", lambda s, w: geardyn.bifurcation(s, "omega", [0.5], progress="yes"), "progress",
     ["'yes'", "callable"]),
    ("bifurcation executor unknown", lambda s, w: geardyn.bifurcation(s, "omega", [0.5], executor=3), "executor", ["3"]),
    ("bifurcation direction list", lambda s, w: geardyn.bifurcation(s, "omega", [0.5], direction=["up"]), "direction",
     ["['up']"]),
    ("bifurcation fixes its swept parameter", lambda s, w: geardyn.bifurcation(s, "b", [0.1, 0.2], b=0.3), "b",
     ["given twice"]),
    ("bifurcation fixes a member of the alias", lambda s, w: geardyn.bifurcation(s, "b", [0.1, 0.2], b_n2=0.3), "b_n2",
     ["conflicts with parameter (b)"]),
    ("parameter_map fixes a member of an axis",
     lambda s, w: geardyn.parameter_map(s, omega=[0.5, 1.0], b=[0.1, 0.2], b_n2=0.3), "b_n2", ["conflicts with b"]),
    ("parameter_map scheduler nonsense",
     lambda s, w: geardyn.parameter_map(s, omega=[0.5, 1.0], b=[0.1], scheduler="nonsense"), "scheduler",
     ["'nonsense'", "tcp://HOST:PORT"]),
    ("parameter_map scheduler a number", lambda s, w: geardyn.parameter_map(s, omega=[0.5, 1.0], b=[0.1], scheduler=5),
     "scheduler", ["5"]),
    ("parameter_map progress 'yes'", lambda s, w: geardyn.parameter_map(s, omega=[0.5, 1.0], b=[0.1], progress="yes"),
     "progress", ["'yes'", "callable"]),
    ("parameter_map resume 'yes'", lambda s, w: geardyn.parameter_map(s, omega=[0.5, 1.0], b=[0.1], resume="yes"),
     "resume", ["'yes'", "True or False"]),
    ("parameter_map config a dict", lambda s, w: geardyn.parameter_map(s, omega=[0.5, 1.0], b=[0.1], config={}),
     "config", ["dict", "SolverOptions"]),
    ("parameter_map store a number", lambda s, w: geardyn.parameter_map(s, omega=[0.5, 1.0], b=[0.1], store=3), "store",
     ["3", ".zarr"]),
    ("parameter_map store .nc", lambda s, w: geardyn.parameter_map(s, omega=[0.5, 1.0], b=[0.1], store=w / "m.nc"),
     "store", ["m.nc", ".zarr"]),
    ("parameter_map store over a user folder",
     lambda s, w: geardyn.parameter_map(s, omega=[0.5, 1.0], b=[0.1], store=w / "keep.zarr", overwrite=True),
     "store", ["keep.zarr", "not written by geardyn"]),
    ("parameter_map store under a file",
     lambda s, w: geardyn.parameter_map(s, omega=[0.5, 1.0], b=[0.1], store=w / "afile" / "m.zarr"), "store",
     ["afile", "not a folder"]),
    ("parameter_map store unwritable", lambda s, w: geardyn.parameter_map(s, omega=[0.5, 1.0], b=[0.1],
                                                                          store="/sys/geardyn-m.zarr"),
     "store", ["/sys", "not writable"]),
    ("open_map of a damaged store", lambda s, w: _damaged_open(w), "store", ["is damaged", "--resume"]),
    ("parameter_map values non-numeric", lambda s, w: geardyn.parameter_map(s, omega=["x", "y"], b=[0.1]), "omega",
     ["numbers"]),
    ("parameter_map huge", lambda s, w: geardyn.parameter_map(s, omega=np.linspace(0.1, 3, 10**6), b=np.arange(1e3)),
     "axes", ["1000000 x 1000", "memory"]),
    ("bifurcation values 2-D", lambda s, w: geardyn.bifurcation(s, "omega", [[0.5, 0.6], [0.7, 0.8]]), "omega",
     ["shape (2, 2)", "1-D"]),
    ("parameter_map axis 2-D", lambda s, w: geardyn.parameter_map(s, omega=np.ones((2, 2)), b=[0.1]), "omega",
     ["shape (2, 2)", "1-D"]),
    ("parameter_map workers 0", lambda s, w: geardyn.parameter_map(s, omega=[0.5, 1.0], b=[0.1], workers=0), "workers",
     [">= 1"]),
    ("write_dataset over a user's file", lambda s, w: _write(w / "keep.nc"), "output", ["not written by geardyn"]),
    ("write_dataset over geardyn's file", lambda s, w: _write(w / "old.nc"), "output", ["overwrite=True"]),
    ("write_dataset into a directory", lambda s, w: _write(w / "adir.nc"), "output", ["is a directory"]),
]


def _damaged_open(workdir):
    """A tiny store made outside the working folder, one chunk replaced by garbage, then opened."""
    import tempfile
    from pathlib import Path

    from geardyn.sweeps.parameter_map import map_layout, open_map, parse_axes
    from geardyn.sweeps.store import MapStore

    system = geardyn.load("single-pair")
    s, x, xs, y, ys = parse_axes(system, dict(omega=np.array([0.5, 1.0]), b=np.array([0.1])))
    layout, _ = map_layout(s, x, xs, y, ys, ("up",), "up", geardyn.SolverOptions(samples=4), "reduced")
    path = Path(tempfile.mkdtemp()) / "m.zarr"
    store = MapStore.create(path, layout)
    store.write_row(0, 0, {name: store.group[name][0, 0] for name in store.row_variables()})
    (path / "kv_max" / "0.0.0.0").write_bytes(b"garbage, not a compressed chunk")
    open_map(path)


def _write(path):
    import xarray as xr

    from geardyn.io import write_dataset

    write_dataset(xr.Dataset({"a": (("x",), np.arange(2.0))}), path)


def test_the_table_is_large_enough():
    assert len(CLI_CASES) + len(API_CASES) >= 60


@pytest.fixture
def workdir(tmp_path, monkeypatch):
    make_workdir(tmp_path)
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("COLUMNS", "60")          # a narrow terminal must not wrap the line
    return tmp_path


def run_main(capsys, args) -> tuple[int, str, str]:
    from geardyn.cli import main

    with pytest.raises(SystemExit) as exit_:
        main([str(a) for a in args])
    out = capsys.readouterr()
    return exit_.value.code, out.out, out.err


@pytest.mark.parametrize("case", CLI_CASES, ids=[c[0] for c in CLI_CASES])
def test_bad_command_line(workdir, capsys, case):
    _, args, must_contain, *extra = case
    if extra:
        name, text = extra[0]
        (workdir / name).write_text(text)
    before = tree(workdir)
    code, out, err = run_main(capsys, args)
    assert code not in (0, None), (out, err)
    assert "Traceback" not in err + out
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("error: "), lines[0]
    for text in must_contain or ["--output"]:
        assert text in lines[0], (text, lines[0])
    assert tree(workdir) == before, "a refused command must not create, change or delete any file"


@pytest.mark.parametrize("case", API_CASES, ids=[c[0] for c in API_CASES])
def test_bad_api_call(workdir, case):
    _, call, field, must_contain = case
    system = geardyn.load("single-pair")
    before = tree(workdir)
    with pytest.raises(GeardynInputError) as info:
        call(system, workdir)
    message = str(info.value)
    assert field in info.value.field, (info.value.field, message)
    assert len(message.splitlines()) == 1
    for text in must_contain:
        assert text in message, (text, message)
    assert tree(workdir) == before


SUBPROCESS_CASES = [CLI_CASES[0], CLI_CASES[6], next(c for c in CLI_CASES if c[0] == "a binary file as a gear train"),
                    next(c for c in CLI_CASES if c[0] == "--scheduler notanaddress")]


@pytest.mark.parametrize("case", SUBPROCESS_CASES, ids=[c[0] for c in SUBPROCESS_CASES])
def test_bad_command_line_as_a_user_runs_it(workdir, case):
    _, args, must_contain, *_ = case
    before = tree(workdir)
    env = dict(os.environ, COLUMNS="60", NO_COLOR="1")
    proc = subprocess.run([sys.executable, "-m", "geardyn", *map(str, args)], capture_output=True, text=True,
                          timeout=120, env=env, cwd=workdir)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and all(text in lines[0] for text in must_contain), proc.stderr
    assert tree(workdir) == before


# ---------------------------------------------------------------- what was refused before and now works
def test_preset_name_as_system_is_loaded():
    run = geardyn.simulate("single-pair", 0.5, transient=2, periods=2)
    same = geardyn.simulate(geardyn.load("single-pair"), 0.5, transient=2, periods=2)
    np.testing.assert_array_equal(run["x"].values, same["x"].values)


def test_missing_parent_folder_is_created(workdir, capsys):
    code, out, err = run_main(capsys, [*SIM, "-o", "nosuchdir/deeper/out.nc"])
    assert code == 0, err
    import xarray as xr

    with xr.open_dataset(workdir / "nosuchdir" / "deeper" / "out.nc") as ds:
        assert "geardyn_output" in ds.attrs and ds.sizes["pair"] == 1
    # geardyn's own output may be replaced, with --overwrite; no temporary file is left
    assert run_main(capsys, [*SIM, "-o", "nosuchdir/deeper/out.nc", "--overwrite"])[0] == 0
    assert sorted(p.name for p in (workdir / "nosuchdir" / "deeper").iterdir()) == ["out.nc"]


def test_overwrite_replaces_only_geardyn_output(workdir, capsys):
    code, _, err = run_main(capsys, [*SIM, "-o", "old.nc", "--overwrite"])
    assert code == 0, err
    import xarray as xr

    with xr.open_dataset(workdir / "old.nc") as ds:
        assert "x" in ds and "geardyn_output" in ds.attrs      # the run, not the old dataset
