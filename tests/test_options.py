"""BakeOptions: one frozen, validated object for every setting of a bake.

The refactor that introduced it changed no result: volumes, metadata and cache keys are held
against files written by the code before it (tests/data/pre-options-*), and a volume saved
then still loads.
"""

from __future__ import annotations

import ast
import json
import re
from dataclasses import FrozenInstanceError, fields
from pathlib import Path

import numpy as np
import pytest

import aogpu
from aogpu import GridError
from aogpu import options as options_module
from aogpu.cli import build_parser
from aogpu.mesh import load_mesh
from aogpu.options import DEFAULTS, BakeOptions, option_roles, options_table

DATA = Path(__file__).parent / "data"
ROOT = Path(__file__).resolve().parents[1]


def _pre_options_cases():
    meta = json.loads((DATA / "pre-options-volumes.json").read_text())
    arrays = np.load(DATA / "pre-options-volumes.npz")
    mesh = (arrays["vertices"], arrays["faces"])
    for name, case in meta.items():
        kwargs = {k: tuple(v) if k == "resolution" and isinstance(v, list) else v for k, v in case["kwargs"].items()}
        yield name, mesh, kwargs, case, arrays


@pytest.mark.parametrize("name", [c[0] for c in _pre_options_cases()])
def test_volumes_metadata_and_keys_unchanged(ctx, name):
    _, mesh, kwargs, case, arrays = next(c for c in _pre_options_cases() if c[0] == name)
    vol = aogpu.bake(mesh, context=ctx, **kwargs)
    np.testing.assert_array_equal(vol.data, arrays[name + "/data"])
    if name + "/octants" in arrays:
        np.testing.assert_array_equal(vol.octants, arrays[name + "/octants"])
    settings = dict(vol.settings)
    settings.pop("gl_renderer")
    # albedo came after those files: a mesh without colours records the default grey.
    assert _pop_albedo(settings) == ([0.5, 0.5, 0.5], "default")
    assert settings == case["settings"]
    opts = BakeOptions(**kwargs)
    assert opts.key(load_mesh(mesh)) == case["key"]
    # The same through an options object, and through the numpy reference.
    again = aogpu.bake(mesh, opts, context=ctx)
    np.testing.assert_array_equal(again.data, vol.data)
    reference_settings = dict(aogpu.reference.bake(mesh, opts).settings)
    assert _pop_albedo(reference_settings) == ([0.5, 0.5, 0.5], "default")
    assert reference_settings == case["reference_settings"]


def _pop_albedo(settings: dict) -> tuple:
    return settings.pop("albedo"), settings.pop("albedo_source")


def test_volume_saved_before_still_loads():
    vol = aogpu.load(DATA / "pre-options-saved.npz")
    arrays = np.load(DATA / "pre-options-volumes.npz")
    np.testing.assert_array_equal(vol.data, arrays["default/data"])
    assert vol.settings["combine"] == "scaled" and vol.resolution == (12, 12, 12)


def test_positional_resolution_and_overrides():
    assert BakeOptions.resolve(16) == BakeOptions(resolution=16)
    assert BakeOptions.resolve((8, 9, 10), two_sided=True) == BakeOptions(resolution=(8, 9, 10), two_sided=True)
    base = BakeOptions(resolution=64, combine="willmott")
    assert BakeOptions.resolve(base, combine="max") == BakeOptions(resolution=64, combine="max")
    assert BakeOptions.resolve(base) is base
    with pytest.raises(TypeError, match="unknown bake option.*two_sidded"):
        BakeOptions.resolve(None, two_sidded=True)
    with pytest.raises(TypeError, match="resolution given twice"):
        BakeOptions.resolve(32, resolution=64)
    with pytest.raises(FrozenInstanceError):
        base.combine = "max"


@pytest.mark.parametrize("changes,message", [
    ({"combine": "median"}, "unknown combine function 'median'"),
    ({"resolution": 0}, "at least 1"),
    ({"resolution": "32"}, "string"),
    ({"resolution": aogpu.CellSize(-1.0)}, "cell size"),
    ({"resolution": aogpu.Longest(0)}, "at least 1"),
    ({"eps": 0.0}, "eps must be > 0"),
    ({"eps": float("nan")}, "finite"),
    ({"bounds": [[0, 0, 0], [1, 0, 1]]}, "empty on y"),
    ({"bounds": [[0, 0], [1, 1]]}, "shape"),
    ({"two_sided": "yes"}, "two_sided must be True or False"),
    ({"voxelize_method": "dda"}, "unknown voxelisation method"),
    ({"sweep_method": "cubes"}, "unknown sweep method"),
    ({"memory_budget": "lots"}, "memory budget"),
    ({"propagation": "rays"}, "unknown propagation"),
    ({"propagation": "solid-angle", "keep_octants": True}, "no swept octants"),
])
def test_validated_on_construction(changes, message):
    with pytest.raises(GridError, match=message):
        BakeOptions(**changes)
    with pytest.raises(GridError, match=message):
        DEFAULTS.replace(**changes)


def test_key_holds_what_changes_the_result_only():
    mesh = load_mesh((np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0.0]]), np.array([[0, 1, 2]])))
    base = BakeOptions(resolution=8)
    roles = option_roles()
    changed = {"resolution": 9, "bounds": [[-1, -1, -1], [2, 2, 2]], "eps": 0.25, "two_sided": True,
               "combine": "average", "exclude_self": False, "keep_octants": True, "distance": True,
               "voxelize_method": "raster", "sweep_method": "planes", "skip_empty": False, "memory_budget": "1G",
               "albedo": (0.8, 0.2, 0.1), "propagation": "solid-angle", "composition": "visibility-finer"}
    assert set(changed) == {f.name for f in fields(BakeOptions)}  # a new field needs a line here
    solid = base.replace(propagation="solid-angle")  # what a composition composes
    for name, value in changed.items():
        start = solid if name == "composition" else base
        differs = start.replace(**{name: value}).key(mesh) != start.key(mesh)
        assert differs == (roles[name] in ("grid", "result", "output")), name
    assert solid.key(mesh) == solid.replace(composition="bands").key(mesh)  # the default adds nothing


def test_solid_angle_keys_carry_the_method_s_revision(monkeypatch):
    # A cache must not serve a solid-angle volume of an older method; sweep keys never change.
    mesh = load_mesh((np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0.0]]), np.array([[0, 1, 2]])))
    solid, sweep = BakeOptions(resolution=8, propagation="solid-angle"), BakeOptions(resolution=8)
    before = solid.key(mesh), sweep.key(mesh)
    monkeypatch.setattr(options_module, "SOLID_ANGLE_REVISION", options_module.SOLID_ANGLE_REVISION + 1)
    assert solid.key(mesh) != before[0] and sweep.key(mesh) == before[1]


def test_cli_flags_parse_into_options():
    args = build_parser().parse_args(["bake", "m.obj", "-r", "16,8,4", "--combine", "willmott", "--keep-self",
                                      "--two-sided", "--bounds", "0,0,0,1,2,3", "--sweep-method", "planes",
                                      "--memory-budget", "2G"])
    assert BakeOptions.from_args(args) == BakeOptions(
        resolution=(16, 8, 4), combine="willmott", exclude_self=False, two_sided=True,
        bounds=((0, 0, 0), (1, 2, 3)), sweep_method="planes", memory_budget="2G")
    assert BakeOptions.from_args(build_parser().parse_args(["bake", "m.obj"])) == DEFAULTS
    render = build_parser().parse_args(["render", "m.obj", "-o", "x.png", "-r", "longest:40"])
    assert BakeOptions.from_args(render) == BakeOptions(resolution=aogpu.Longest(40))


def test_readme_option_table_is_generated_from_the_fields():
    readme = (ROOT / "README.md").read_text()
    found = re.search(r"<!-- options-table -->\n(.*?)\n<!-- /options-table -->", readme, re.S)
    assert found, "README.md lost its option table markers"
    assert found.group(1).strip() == options_table(), "regenerate it: python -m aogpu.options"


def test_no_other_module_lists_the_settings():
    """Outside aogpu/options.py, no function takes three or more bake settings as parameters:
    they take a BakeOptions (or the one or two a stage uses)."""
    names = {f.name for f in fields(BakeOptions)}
    offenders = []
    for path in sorted((ROOT / "aogpu").rglob("*.py")):
        if path.name == "options.py":
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                a = node.args
                params = {p.arg for p in a.posonlyargs + a.args + a.kwonlyargs}
                if len(params & names) >= 3:
                    offenders.append(f"{path.relative_to(ROOT)}:{node.lineno} {node.name}{sorted(params & names)}")
    assert not offenders, offenders
