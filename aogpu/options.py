"""``BakeOptions``: every setting of a bake, named, defaulted and validated in one place.

A bake's settings used to be spelled out again by each path that needed them (``bake``, the
numpy reference, ``LiveBake``, the cache key, the metadata, the CLI, the viewer, the
benchmarks). They are now the fields of one frozen dataclass, and those paths take it:

* construction validates every field (the typed errors of :mod:`aogpu.errors`);
* :meth:`BakeOptions.grid` gives the bake's grid for a mesh;
* :meth:`BakeOptions.key` gives the cache key, :meth:`BakeOptions.metadata` the volume's
  ``settings`` dict;
* :meth:`BakeOptions.add_arguments` / :meth:`BakeOptions.from_args` are the CLI flags.

Each field's ``metadata`` says what it does to a bake (its *role*), its help text and its
command-line flag; :func:`options_table` renders them as the README's option table.
Adding a setting means adding one field here and using it in the stage that needs it.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
from dataclasses import dataclass, field, fields, replace
from typing import Any, Mapping, Optional, Sequence, Union

import numpy as np

from .version import __version__
from .errors import GridError
from .grid import (COMBINE_MODES, DEFAULT_COMBINE, DEFAULT_EPS, DEFAULT_EXCLUDE_SELF, PROPAGATIONS, SWEEP_METHODS,
                   VOXELIZE_METHODS, CellSize, Grid, Longest, Resolution, check_bounds, fitted_grid,
                   grown_bounds, parse_resolution)
from .memory import parse_memory_budget
from .mesh import DEFAULT_ALBEDO
from .solid_angle import COMPOSITIONS
from .solid_angle import REVISION as SOLID_ANGLE_REVISION

#: What a field does to a bake. ``grid`` and ``result`` fields change the volume and are in
#: the cache key; ``output`` fields add outputs (also in the key); ``speed`` fields choose how
#: the work is done (identical results, not in the key); ``limit`` fields refuse bakes.
ROLES = ("grid", "result", "output", "speed", "limit")


def _option(default: Any, role: str, help: str, *, flag: Optional[str] = None,
            short: Optional[str] = None, dest: Optional[str] = None) -> Any:
    # ``dest``: the argparse name when the field's own is taken by another command's option
    # (``distance``: ``aogpu render --distance`` is the camera's).
    assert role in ROLES
    return field(default=default, metadata={"role": role, "help": help, "flag": flag, "short": short,
                                            "dest": dest})


@dataclass(frozen=True)
class BakeOptions:
    """Everything that decides what a bake produces and how. Frozen and validated.

    ``BakeOptions(resolution=64, two_sided=True)``; derive variants with
    :meth:`replace` (validated again). Units: ``bounds`` and cell sizes in mesh units,
    ``memory_budget`` in bytes (or a string such as ``"2G"``).
    """

    resolution: Resolution = _option(
        32, "grid", "cells per axis: N (a cube), (nx, ny, nz), Longest(N) or CellSize(size) for cubic cells",
        flag="--resolution", short="-r")
    bounds: Optional[tuple[tuple[float, float, float], tuple[float, float, float]]] = _option(
        None, "grid", "explicit box [[xmin, ymin, zmin], [xmax, ymax, zmax]] in mesh units (else the mesh box grown by eps)",
        flag="--bounds")
    eps: float = _option(DEFAULT_EPS, "grid", "bounds growth parameter: each side grows by sqrt(d_y*d_z/(4*pi*eps)) (Malmer et al.)",
                         flag="--eps")
    two_sided: bool = _option(False, "result", "seed back faces too (for open meshes with inconsistent normals)",
                              flag="--two-sided")
    combine: str = _option(DEFAULT_COMBINE, "result", f"sweep combine function: {', '.join(COMBINE_MODES)}",
                           flag="--combine")
    exclude_self: bool = _option(DEFAULT_EXCLUDE_SELF, "result",
                                 "leave each cell's own seed out of what it sees (CLI: --keep-self turns it off)",
                                 flag="--keep-self")
    propagation: str = _option(
        "sweep", "result", "how occlusion spreads: sweep (the diagonal sweeps) or solid-angle (the facing "
                           "surface's solid angle on a pyramid of cells: sees along the axes, 1.4-5.1x the sweep's bake on llvmpipe; "
                           "combine and exclude_self then do not apply)",
        flag="--propagation")
    composition: str = _option(
        "bands", "result", "how the solid-angle propagation composes its levels: bands (each level over the "
                           "coarser ones as independent occluders), visibility-finer (distance zones summed near to far, "
                           "each source hidden where nearer zones cover its direction: the plate test within 0.03 "
                           "where bands miss by 0.04, at 1.2-2.4x the bands' bake on llvmpipe) or visibility-finer-own (the "
                           "same with each cell's own surface exact: mean RMSE 0.057 against 0.060 at 32^3); needs "
                           "propagation solid-angle",
        flag="--composition")
    keep_octants: bool = _option(False, "output", "also return the 8 swept values per cell (AOVolume.octants)")
    distance: bool = _option(False, "output",
                             "also bake a distance field on the same grid (AOVolume.distance, mesh units, "
                             "negative inside closed meshes)", flag="--distance-field", dest="distance_field")
    voxelize_method: Optional[str] = _option(
        None, "speed", f"voxeliser layout: {', '.join(VOXELIZE_METHODS)} (default: per device, or $AOGPU_VOXELIZE)",
        flag="--voxelize-method")
    sweep_method: Optional[str] = _option(
        None, "speed", f"sweep layout: {', '.join(SWEEP_METHODS)} (default: per device, or $AOGPU_SWEEP)",
        flag="--sweep-method")
    skip_empty: bool = _option(True, "speed", "never sweep cells upstream of the mesh's box (identical results)")
    memory_budget: Optional[Union[int, str]] = _option(
        None, "limit", "refuse bakes needing more memory, bytes or e.g. 2G (default $AOGPU_MEMORY_BUDGET, else 4G)",
        flag="--memory-budget")
    albedo: Optional[tuple[float, float, float]] = _option(
        None, "output", "the model's diffuse reflectance in the metadata, for the first bounce: linear R,G,B in "
                        "[0, 1] (None: the area-weighted mean of the mesh's vertex, face, texture or material colours, "
                        f"else grey {DEFAULT_ALBEDO[0]})",
        flag="--albedo")

    def __post_init__(self) -> None:
        res = self.resolution
        if isinstance(res, Longest):
            parse_resolution(res.cells)
        elif isinstance(res, CellSize):
            size = res.size
            if isinstance(size, bool) or not isinstance(size, (int, float, np.integer, np.floating)) \
                    or not math.isfinite(size) or size <= 0:
                raise GridError(f"cell size must be a finite number > 0, got {size!r}")
        else:
            parsed = parse_resolution(res)
            # An int stays an int (a cube) so metadata and descriptions read as given.
            object.__setattr__(self, "resolution", parsed if not isinstance(res, (int, np.integer)) else int(res))
        if self.bounds is not None:
            b = check_bounds(self.bounds)
            object.__setattr__(self, "bounds", tuple(tuple(float(v) for v in row) for row in b))
        else:
            grown_bounds(np.zeros(3), np.ones(3), self.eps)  # validates eps with the grid's message
        for name in ("two_sided", "exclude_self", "keep_octants", "distance", "skip_empty"):
            value = getattr(self, name)
            if not isinstance(value, (bool, np.bool_)):
                raise GridError(f"{name} must be True or False, not {value!r}")
            object.__setattr__(self, name, bool(value))
        if self.combine not in COMBINE_MODES:
            raise GridError(f"unknown combine function {self.combine!r}; choose one of {', '.join(COMBINE_MODES)}")
        if self.propagation not in PROPAGATIONS:
            raise GridError(f"unknown propagation {self.propagation!r}; choose one of {', '.join(PROPAGATIONS)}")
        if self.composition not in COMPOSITIONS:
            raise GridError(f"unknown composition {self.composition!r}; choose one of {', '.join(COMPOSITIONS)}")
        if self.composition != "bands" and self.propagation != "solid-angle":
            raise GridError(f"composition {self.composition!r} composes the solid-angle propagation's levels; "
                            "pass propagation='solid-angle' (CLI: --propagation solid-angle)")
        if self.keep_octants and self.propagation != "sweep":
            raise GridError(f"propagation {self.propagation!r} has no swept octants to keep; "
                            "bake with keep_octants=False or propagation='sweep'")
        if self.voxelize_method is not None and self.voxelize_method not in VOXELIZE_METHODS:
            raise GridError(f"unknown voxelisation method {self.voxelize_method!r}; "
                            f"choose one of {', '.join(VOXELIZE_METHODS)}")
        if self.sweep_method is not None and self.sweep_method not in SWEEP_METHODS:
            raise GridError(f"unknown sweep method {self.sweep_method!r}; choose one of {', '.join(SWEEP_METHODS)}")
        if self.memory_budget is not None:
            parse_memory_budget(self.memory_budget)
        if self.albedo is not None:
            object.__setattr__(self, "albedo", check_albedo(self.albedo))

    # -- building ----------------------------------------------------------------------------
    @classmethod
    def resolve(cls, options: Union["BakeOptions", Resolution, None] = None, **overrides: Any) -> "BakeOptions":
        """``options`` (a :class:`BakeOptions`, or a resolution for today's positional
        ``bake(mesh, 32)``) with ``overrides`` applied; unknown names raise ``TypeError``."""
        names = {f.name for f in fields(cls)}
        unknown = sorted(set(overrides) - names)
        if unknown:
            raise TypeError(f"unknown bake option(s) {', '.join(unknown)}; the options are {', '.join(sorted(names))}")
        if options is None:
            return cls(**overrides)
        if isinstance(options, cls):
            return options.replace(**overrides) if overrides else options
        if "resolution" in overrides:
            raise TypeError("resolution given twice (positionally and as resolution=)")
        return cls(resolution=options, **overrides)

    def replace(self, **changes: Any) -> "BakeOptions":
        """A copy with ``changes`` (validated)."""
        return replace(self, **changes)

    # -- what the stages use -----------------------------------------------------------------
    @property
    def explicit_bounds(self) -> bool:
        return self.bounds is not None

    def grid(self, mesh) -> Grid:
        """The grid the bake uses for ``mesh`` (an :class:`aogpu.mesh.Mesh`): the explicit
        ``bounds`` if given, else the mesh box grown by ``eps``."""
        if self.bounds is None:
            lo, hi = mesh.bounds
            box = grown_bounds(lo, hi, self.eps)
        else:
            box = np.asarray(self.bounds, dtype=np.float64)
        if isinstance(self.resolution, (Longest, CellSize)):
            return fitted_grid(box, self.resolution)
        return Grid.make(box, self.resolution)

    def key(self, mesh, grid: Optional[Grid] = None) -> str:
        """Cache key (hex sha256): the mesh's content and every field that changes the result
        (``grid``, ``result`` and ``output`` roles). ``speed`` and ``limit`` fields are not in it."""
        grid = grid if grid is not None else self.grid(mesh)
        payload = {
            **self._albedo_key(mesh),
            "mesh": mesh.digest,
            "bounds": np.asarray(grid.bounds, dtype=np.float64).tobytes().hex(),
            "resolution": list(grid.resolution),
            "two_sided": self.two_sided,
            "combine": self.combine,
            "exclude_self": self.exclude_self,
            "octants": self.keep_octants,
        }
        if self.propagation != "sweep":  # keys of sweep bakes stay what they were
            payload["propagation"] = self.propagation
            payload["revision"] = SOLID_ANGLE_REVISION  # no volume of an older method is served
        if self.composition != "bands":  # keys of the bands' bakes stay what they were
            payload["composition"] = self.composition
        if self.distance:  # only when asked, so every key from before stays valid
            payload["distance"] = True
        return hashlib.sha256(json.dumps(payload, sort_keys=True).encode()).hexdigest()

    def _albedo_key(self, mesh) -> dict[str, Any]:
        albedo, _ = self.resolved_albedo(mesh)
        # Only when not grey: a grey volume keeps the key it had before albedo existed.
        return {} if albedo == DEFAULT_ALBEDO else {"albedo": list(albedo)}

    def resolved_albedo(self, mesh) -> tuple[tuple[float, float, float], str]:
        """The albedo a bake of ``mesh`` records and where it came from: this option
        (``option``), the mesh's own colours (``vertex colours``, ``face colours``, ``texture``),
        else :data:`~aogpu.mesh.DEFAULT_ALBEDO` (``default``)."""
        if self.albedo is not None:
            return self.albedo, "option"
        if getattr(mesh, "albedo", None) is not None:
            return tuple(mesh.albedo), mesh.albedo_source
        return DEFAULT_ALBEDO, "default"

    def metadata(self, mesh, method: str) -> dict[str, Any]:
        """The ``settings`` dict a volume carries (and every file format stores)."""
        albedo, albedo_source = self.resolved_albedo(mesh)
        settings = {
            "method": method,
            "combine": self.combine,
            "exclude_self": self.exclude_self,
            "two_sided": self.two_sided,
            "eps": None if self.explicit_bounds else float(self.eps),
            "bounds_mode": "explicit" if self.explicit_bounds else "grown",
            "mesh": mesh.name,
            "mesh_sha256": mesh.digest,
            "faces": int(len(mesh.faces)),
            "dropped_faces": int(mesh.dropped_faces),
            "aogpu_version": __version__,
            "albedo": list(albedo),
            "albedo_source": albedo_source,
        }
        if self.propagation != "sweep":  # a volume without the entry was swept (as before it existed)
            settings["propagation"] = self.propagation
        if self.composition != "bands":
            settings["composition"] = self.composition
        return settings

    def describe(self) -> str:
        """One short line, e.g. ``32^3 scaled one-sided vox:auto sweep:auto``; under the
        solid-angle propagation, which has no combine function, ``32^3 solid-angle ...``."""
        sides = "two-sided" if self.two_sided else "one-sided"
        spread = self.combine if self.propagation == "sweep" else self.propagation
        if self.composition != "bands":
            spread += f"+{self.composition}"
        return (f"{describe_resolution(self.resolution)} {spread} {sides} "
                f"vox:{self.voxelize_method or 'auto'} sweep:{self.sweep_method or 'auto'}")

    # -- command line -------------------------------------------------------------------------
    @classmethod
    def add_arguments(cls, parser: argparse.ArgumentParser, names: Optional[Sequence[str]] = None) -> None:
        """Add the flags of the fields ``names`` (default: every field that has a flag)."""
        for f in fields(cls):
            flag = f.metadata["flag"]
            if flag is None or (names is not None and f.name not in names):
                continue
            flags = [f.metadata["short"], flag] if f.metadata["short"] else [flag]
            help_text = f"{f.metadata['help']} (default {_default_text(f.default)})"
            if f.name == "exclude_self":
                parser.add_argument(flag, dest="keep_self", action="store_true",
                                    help="keep each cell's own seed in what it sees (Willmott's published "
                                         "sweep: --combine willmott --keep-self)")
            elif isinstance(f.default, bool):
                parser.add_argument(*flags, dest=f.metadata["dest"] or f.name, action="store_true",
                                    help=f.metadata["help"])
            else:
                kwargs: dict[str, Any] = {"dest": f.name, "default": None, "help": help_text}
                if f.name == "resolution":
                    kwargs["type"] = parse_resolution_text
                elif f.name == "bounds":
                    kwargs["type"] = parse_bounds_text
                    kwargs["metavar"] = "X0,Y0,Z0,X1,Y1,Z1"
                elif f.name == "eps":
                    kwargs["type"] = float
                elif f.name == "albedo":
                    kwargs["type"] = parse_albedo_text
                    kwargs["metavar"] = "R,G,B"
                # Names (combine, methods) are checked by BakeOptions itself, so the CLI and
                # the library refuse them with the same typed error.
                parser.add_argument(*flags, **kwargs)

    @classmethod
    def from_args(cls, args: argparse.Namespace, **overrides: Any) -> "BakeOptions":
        """The options an ``argparse`` namespace from :meth:`add_arguments` asks for."""
        values: dict[str, Any] = {}
        for f in fields(cls):
            if f.name == "exclude_self":
                if getattr(args, "keep_self", False):
                    values["exclude_self"] = False
                continue
            value = getattr(args, f.metadata["dest"] or f.name, None)
            if value is None or (isinstance(f.default, bool) and value is False):
                continue
            values[f.name] = value
        values.update(overrides)
        return cls(**values)


DEFAULTS = BakeOptions()


def describe_resolution(resolution: Resolution) -> str:
    """``32^3``, ``64x32x48``, ``longest:64`` or ``cell:0.05``."""
    if isinstance(resolution, Longest):
        return f"longest:{resolution.cells}"
    if isinstance(resolution, CellSize):
        return f"cell:{resolution.size:g}"
    if isinstance(resolution, (int, np.integer)):
        return f"{int(resolution)}^3"
    nx, ny, nz = resolution
    return f"{nx}x{ny}x{nz}"


def parse_resolution_text(text: str) -> Resolution:
    """The CLI's ``-r``: ``N``, ``NX,NY,NZ``, ``longest:N`` or ``cell:SIZE``."""
    kind, sep, value = text.partition(":")
    try:
        if sep and kind == "longest":
            return Longest(int(value))
        if sep and kind == "cell":
            return CellSize(float(value))
        values = [int(p) for p in text.split(",")]
    except ValueError:
        values = []
    if len(values) == 1:
        return values[0]
    if len(values) == 3:
        return (values[0], values[1], values[2])
    raise argparse.ArgumentTypeError(f"resolution must be N, NX,NY,NZ, longest:N or cell:SIZE, got {text!r}")


def parse_bounds_text(text: str) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """The CLI's ``--bounds X0,Y0,Z0,X1,Y1,Z1`` (checked for order by :class:`BakeOptions`)."""
    try:
        values = [float(p) for p in text.split(",")]
    except ValueError:
        values = []
    if len(values) != 6:
        raise argparse.ArgumentTypeError(f"bounds must be six numbers X0,Y0,Z0,X1,Y1,Z1, got {text!r}")
    return (tuple(values[:3]), tuple(values[3:]))


def check_albedo(value: Any) -> tuple[float, float, float]:
    """Three finite numbers in [0, 1] (linear RGB reflectance), or a GridError saying so."""
    try:
        rgb = tuple(float(v) for v in value)
    except (TypeError, ValueError):
        rgb = ()
    if isinstance(value, (str, bytes)) or len(rgb) != 3 or not all(math.isfinite(v) and 0.0 <= v <= 1.0 for v in rgb):
        raise GridError(f"albedo must be three numbers in [0, 1] (linear R, G, B), got {value!r}")
    return rgb


def parse_albedo_text(text: str) -> tuple[float, ...]:
    """The CLI's ``--albedo R,G,B`` (or one grey value), range-checked by :class:`BakeOptions`."""
    try:
        values = tuple(float(p) for p in text.split(","))
    except ValueError:
        values = ()
    if len(values) == 1:
        values = values * 3
    if len(values) != 3:
        raise argparse.ArgumentTypeError(f"albedo must be R,G,B (or one grey value), got {text!r}")
    return values


def _default_text(value: Any) -> str:
    if isinstance(value, (int, float, str)) and not isinstance(value, bool):
        return describe_resolution(value) if isinstance(value, int) else str(value)
    return "none" if value is None else str(value)


def options_table() -> str:
    """The README's option table (Markdown), from the fields' metadata: one row per field."""
    rows = ["| option | CLI | default | role | what it does |", "|---|---|---|---|---|"]
    for f in fields(BakeOptions):
        flag = f.metadata["flag"]
        cli = "—" if flag is None else f"`{f.metadata['short']}`, `{flag}`" if f.metadata["short"] else f"`{flag}`"
        default = f"`{f.default!r}`"
        rows.append(f"| `{f.name}` | {cli} | {default} | {f.metadata['role']} | {f.metadata['help']} |")
    return "\n".join(rows)


def option_roles() -> Mapping[str, str]:
    """Field name -> role (see :data:`ROLES`)."""
    return {f.name: f.metadata["role"] for f in fields(BakeOptions)}


if __name__ == "__main__":  # pragma: no cover
    print(options_table())
