"""Ray-traced ground truth for the AO term, and the receivers it is measured at.

The AO term at a point ``p`` with unit normal ``n`` is ``(1/pi) * integral of V(p, w) max(0, n.w)``
over the sphere, ``V = 1`` where a ray from ``p`` hits the mesh at any distance: the quantity
``AOVolume.occlusion`` returns. It is estimated by cosine-weighted, stratified Monte-Carlo ray
casting through Embree (``embreex``, via trimesh's ``ray_pyembree``), so the estimate is the
plain mean of ``V`` over the rays.

Receivers come from the mesh alone, never from a volume being judged (:func:`make_receivers`):

* ``ground``: points on the plane the model stands on, normal up, over the grown box's footprint;
* ``surface``: points just off the model's surface along its face normals;
* ``air``: random points with random normals in the grown box, outside the mesh by generalized
  winding number (the shared meshes are not closed, so a ray-parity or nearby probe is unsafe).

Results are cached on disk (``$AOGPU_CACHE`` or ``~/.cache/aogpu``), keyed by the mesh's content
digest and every sampling setting, and written atomically.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional

import numpy as np

from .atomic import atomic_path
from .errors import AogpuError, MeshError
from .grid import DEFAULT_EPS, grown_bounds
from .mesh import Mesh

#: Receiver classes, in report order.
RECEIVER_CLASSES = ("ground", "surface", "air")

#: The up axis of each shared test mesh (``../shared/meshes``), stated, not guessed: the ground
#: plane lies at the model's lowest point along it. fandisk rests on its large flat face at
#: z = 0 (normal +z, a quarter of its area), so its up is -z.
MESH_UP: dict[str, str] = {
    "plant2": "+z",
    "stanford-bunny": "+y",
    "spot": "+y",
    "teapot": "+y",
    "fandisk": "-z",
}

#: Version of the sampling code; part of the cache key, bump it when results would change.
GROUNDTRUTH_VERSION = 1


def parse_up(up: str) -> np.ndarray:
    """``'+y'``, ``'-z'``, ... to a unit axis vector (3,)."""
    text = up.strip().lower()
    if len(text) == 1:
        text = "+" + text
    if len(text) != 2 or text[0] not in "+-" or text[1] not in "xyz":
        raise AogpuError(f"up axis must be one of +x -x +y -y +z -z, got {up!r}")
    v = np.zeros(3)
    v["xyz".index(text[1])] = 1.0 if text[0] == "+" else -1.0
    return v


def embree_intersector(mesh: Mesh):
    """trimesh's Embree intersector for ``mesh``; raises if Embree (``embreex``) is missing.

    trimesh falls back silently to a pure-Python intersector that is ~100x slower, so the
    Embree class is named explicitly here.
    """
    import trimesh  # lazy: heavy third-party, and Embree below is optional (the bench extra)

    try:
        from trimesh.ray.ray_pyembree import RayMeshIntersector
    except ImportError:
        raise AogpuError("ray casting needs Embree: pip install embreex (or aogpu[bench])") from None
    tm = trimesh.Trimesh(vertices=mesh.vertices, faces=mesh.faces, process=False)
    return RayMeshIntersector(tm)


def any_hit(intersector, origins: np.ndarray, directions: np.ndarray, chunk: int = 1 << 20) -> np.ndarray:
    """Whether each ray (origins (N, 3), unit directions (N, 3)) hits the mesh; (N,) bool."""
    out = np.empty(len(origins), dtype=bool)
    for s in range(0, len(origins), chunk):
        out[s:s + chunk] = intersector.intersects_any(origins[s:s + chunk], directions[s:s + chunk])
    return out


def under_model(mesh: Mesh, points: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """Which receivers (points (N, 3), unit normals (N, 3)) have the model straight above them:
    the ray along the normal hits it; (N,) bool. For the ground receivers these are the
    points under the model's footprint, which no camera above the ground sees where the
    model rests on it."""
    return any_hit(embree_intersector(mesh), np.asarray(points, np.float64), np.asarray(normals, np.float64))


def orthonormal_frames(normals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit tangents (N, 3) each, completing unit ``normals`` (N, 3) to right-handed frames."""
    n = normals
    # Duff et al. 2017, "Building an orthonormal basis, revisited": branch-free, no singularity.
    sign = np.where(n[:, 2] >= 0.0, 1.0, -1.0)
    a = -1.0 / (sign + n[:, 2])
    b = n[:, 0] * n[:, 1] * a
    t = np.stack([1.0 + sign * n[:, 0] ** 2 * a, sign * b, -sign * n[:, 0]], axis=1)
    u = np.stack([b, sign + n[:, 1] ** 2 * a, -n[:, 1]], axis=1)
    return t, u


def stratified_halves(rays: int) -> tuple[int, int, int]:
    """``rays`` per receiver as two independently jittered halves: the rays of a half and its
    ``n_u`` x ``n_v`` strata (``n_u`` the largest divisor of the half not above its root).
    Raises :class:`AogpuError` unless ``rays`` is even and at least 2."""
    if rays < 2 or rays % 2:
        raise AogpuError(f"rays per receiver must be an even number >= 2, got {rays}")
    half = rays // 2
    n_u = int(math.floor(math.sqrt(half)))
    while half % n_u:
        n_u -= 1
    return half, n_u, half // n_u


def stratified_cosine_directions(normals: np.ndarray, n_u: int, n_v: int,
                                 rng: np.random.Generator) -> np.ndarray:
    """Cosine-weighted directions (N, n_u * n_v, 3) around unit ``normals`` (N, 3).

    One jittered sample per cell of an ``n_u x n_v`` grid over the unit square, mapped by
    Malley's method (uniform on the disc by area, lifted to the hemisphere).
    """
    n = len(normals)
    iu, iv = np.meshgrid(np.arange(n_u), np.arange(n_v), indexing="ij")
    u = (iu.ravel()[None, :] + rng.random((n, n_u * n_v))) / n_u
    v = (iv.ravel()[None, :] + rng.random((n, n_u * n_v))) / n_v
    r = np.sqrt(u)
    phi = 2.0 * math.pi * v
    x, y, z = r * np.cos(phi), r * np.sin(phi), np.sqrt(np.maximum(1.0 - u, 0.0))
    t, b = orthonormal_frames(normals)
    return x[..., None] * t[:, None, :] + y[..., None] * b[:, None, :] + z[..., None] * normals[:, None, :]


@dataclass
class GroundTruth:
    """AO term and its standard error at receivers of one class.

    ``points``, ``normals``: (N, 3) mesh coordinates, unit normals. ``ao``: (N,) estimate.
    ``stderr``: (N,) standard error of ``ao``, from the spread between two independent
    stratified halves of the rays (so it reflects the stratification's real gain).
    """

    points: np.ndarray
    normals: np.ndarray
    ao: np.ndarray
    stderr: np.ndarray


def ambient_occlusion(intersector, points: np.ndarray, normals: np.ndarray, rays: int = 512,
                      seed: int = 0, origin_offset: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Monte-Carlo AO term (N,) and its standard error (N,) at ``points`` with unit ``normals``.

    ``rays`` per receiver (even, split in two independently jittered stratified halves; the
    halves' difference estimates the error). ``origin_offset`` (mesh units) moves ray origins
    along the normal so a receiver on a face does not hit that face.
    """
    half, n_u, n_v = stratified_halves(rays)
    points = np.asarray(points, np.float64)
    normals = np.asarray(normals, np.float64)
    rng = np.random.default_rng(seed)
    origins = points + origin_offset * normals
    estimates = []
    for _ in range(2):
        dirs = stratified_cosine_directions(normals, n_u, n_v, rng)
        o = np.repeat(origins, half, axis=0)
        hits = any_hit(intersector, o, dirs.reshape(-1, 3)).reshape(len(points), half)
        estimates.append(hits.mean(axis=1))
    ao = 0.5 * (estimates[0] + estimates[1])
    stderr = 0.5 * np.abs(estimates[0] - estimates[1])
    return ao, stderr


# -- winding numbers ---------------------------------------------------------------------------
def winding_numbers(vertices: np.ndarray, faces: np.ndarray, points: np.ndarray,
                    max_pairs: int = 1 << 20) -> np.ndarray:
    """Generalized winding number (Jacobson et al. 2013) of a triangle soup at ``points`` (P, 3).

    Sum over triangles of their signed solid angle (Van Oosterom and Strackee 1983) over 4 pi:
    1 inside a closed, outward-wound mesh, 0 outside, and a smooth in-between value near holes,
    which is why it decides inside/outside for the open shared meshes. Exact, O(P * F), chunked.
    """
    tri = np.asarray(vertices, np.float64)[np.asarray(faces)]
    pts = np.asarray(points, np.float64)
    out = np.zeros(len(pts))
    step = max(1, max_pairs // max(len(tri), 1))
    for s in range(0, len(pts), step):
        p = pts[s:s + step]
        a = tri[None, :, 0, :] - p[:, None, :]
        b = tri[None, :, 1, :] - p[:, None, :]
        c = tri[None, :, 2, :] - p[:, None, :]
        la, lb, lc = (np.linalg.norm(x, axis=-1) for x in (a, b, c))
        det = np.einsum("pfi,pfi->pf", a, np.cross(b, c))
        den = (la * lb * lc + np.einsum("pfi,pfi->pf", a, b) * lc
               + np.einsum("pfi,pfi->pf", b, c) * la + np.einsum("pfi,pfi->pf", c, a) * lb)
        out[s:s + step] = np.arctan2(det, den).sum(axis=1) / (2.0 * math.pi)
    return out


# -- receivers -------------------------------------------------------------------------------
def face_normals(mesh: Mesh) -> np.ndarray:
    tri = mesh.triangles
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    return n / np.linalg.norm(n, axis=1, keepdims=True)


def make_receivers(mesh: Mesh, up: str, count: int, seed: int = 0,
                   eps: float = DEFAULT_EPS) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Receivers ``{class: (points (N, 3), normals (N, 3))}`` with ``count`` per class.

    Surface receivers sit ``SURFACE_OFFSET`` times the mesh box diagonal off their face along
    its normal. ``up`` (e.g. ``'+y'``) places the ground plane at the model's lowest point.
    """
    rng = np.random.default_rng(seed)
    box = mesh.bounds
    diag = float(np.linalg.norm(box[1] - box[0]))
    grown = grown_bounds(box[0], box[1], eps)
    out: dict[str, tuple[np.ndarray, np.ndarray]] = {}

    out["ground"] = _ground_points(mesh, up, count, rng, eps)

    # Surface: area-weighted points on faces, pushed off along the face normal.
    tri = mesh.triangles
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    f = rng.choice(len(tri), size=count, p=area / area.sum())
    r1, r2 = rng.random(count), rng.random(count)
    s = np.sqrt(r1)
    bary = np.stack([1 - s, s * (1 - r2), s * r2], axis=1)
    fn = face_normals(mesh)[f]
    pts = np.einsum("nk,nki->ni", bary, tri[f]) + SURFACE_OFFSET * diag * fn
    out["surface"] = (pts, fn)

    # Air: uniform in the grown box, uniform normals, kept where the winding number says outside.
    kept_p, kept_n = [], []
    have = 0
    for _ in range(64):
        cand = grown[0] + rng.random((2 * count, 3)) * (grown[1] - grown[0])
        w = winding_numbers(mesh.vertices, mesh.faces, cand)
        ok = np.abs(w) < 0.5
        cand = cand[ok]
        nrm = rng.normal(size=(len(cand), 3))
        nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
        kept_p.append(cand)
        kept_n.append(nrm)
        have += len(cand)
        if have >= count:
            break
    if have < count:
        raise MeshError(f"{mesh.name}: could not find {count} points outside the mesh in its grown box")
    out["air"] = (np.concatenate(kept_p)[:count], np.concatenate(kept_n)[:count])
    return out


def _ground_points(mesh: Mesh, up: str, count: int, rng: np.random.Generator,
                   eps: float) -> tuple[np.ndarray, np.ndarray]:
    # Ground: the plane through the model's lowest point along up, over the grown footprint.
    # A tiny lift keeps the points on the open side of the plane the mesh may touch.
    box = mesh.bounds
    diag = float(np.linalg.norm(box[1] - box[0]))
    grown = grown_bounds(box[0], box[1], eps)
    up_v = parse_up(up)
    axis = int(np.argmax(np.abs(up_v)))
    lowest = box[0, axis] if up_v[axis] > 0 else box[1, axis]
    pts = grown[0] + rng.random((count, 3)) * (grown[1] - grown[0])
    pts[:, axis] = lowest + up_v[axis] * 1e-4 * diag
    return pts, np.tile(up_v, (count, 1))


def ground_receivers(mesh: Mesh, up: str, count: int, seed: int = 0,
                     eps: float = DEFAULT_EPS) -> tuple[np.ndarray, np.ndarray]:
    """The ``ground`` receivers of :func:`make_receivers` alone (the same points for the same
    seed), without the costlier surface and air classes."""
    return _ground_points(mesh, up, count, np.random.default_rng(seed), eps)


#: Surface receivers sit this fraction of the mesh box diagonal off their face.
SURFACE_OFFSET = 0.005


# -- cache -----------------------------------------------------------------------------------
def cache_dir() -> Path:
    """``$AOGPU_CACHE`` if set, else ``~/.cache/aogpu``."""
    env = os.environ.get("AOGPU_CACHE")
    return Path(env) if env else Path.home() / ".cache" / "aogpu"


@dataclass
class GroundTruthSet:
    """Ground truth of one mesh: ``classes[name]`` is a :class:`GroundTruth`; ``key`` its cache key."""

    classes: dict[str, GroundTruth]
    settings: dict = field(default_factory=dict)
    key: str = ""
    seconds: float = 0.0
    cached: bool = False


def ground_truth(mesh: Mesh, up: str, count: int = 1000, rays: int = 512, seed: int = 0,
                 eps: float = DEFAULT_EPS, cache: Optional[Path] = None,
                 use_cache: bool = True) -> GroundTruthSet:
    """Receivers and their ray-traced AO for ``mesh``, from the cache when the key matches."""
    settings = {"version": GROUNDTRUTH_VERSION, "mesh_sha256": mesh.digest, "up": up, "count": int(count),
                "rays": int(rays), "seed": int(seed), "eps": float(eps), "surface_offset": SURFACE_OFFSET,
                "ray_origin_offset": RAY_ORIGIN_OFFSET}
    key = hashlib.sha256(json.dumps(settings, sort_keys=True).encode()).hexdigest()[:24]
    folder = cache or cache_dir()
    path = folder / f"groundtruth-{key}.npz"
    if use_cache and path.is_file():
        try:
            with np.load(path, allow_pickle=False) as z:
                classes = {c: GroundTruth(z[f"{c}_points"], z[f"{c}_normals"], z[f"{c}_ao"], z[f"{c}_stderr"])
                           for c in RECEIVER_CLASSES}
            return GroundTruthSet(classes, settings, key, 0.0, cached=True)
        except (OSError, ValueError, KeyError):
            pass  # a damaged cache entry is recomputed and replaced
    t0 = time.perf_counter()
    receivers = make_receivers(mesh, up, count, seed, eps)
    intersector = embree_intersector(mesh)
    diag = float(np.linalg.norm(mesh.bounds[1] - mesh.bounds[0]))
    classes = {}
    for i, c in enumerate(RECEIVER_CLASSES):
        p, n = receivers[c]
        ao, se = ambient_occlusion(intersector, p, n, rays, seed=seed * 101 + i,
                                   origin_offset=RAY_ORIGIN_OFFSET * diag)
        classes[c] = GroundTruth(p, n, ao, se)
    seconds = time.perf_counter() - t0
    if use_cache:
        try:
            folder.mkdir(parents=True, exist_ok=True)
            arrays = {}
            for c, g in classes.items():
                arrays.update({f"{c}_points": g.points, f"{c}_normals": g.normals, f"{c}_ao": g.ao,
                               f"{c}_stderr": g.stderr})
            with atomic_path(path, suffix=".npz") as tmp:
                np.savez_compressed(tmp, **arrays)
        except (OSError, AogpuError):
            pass  # an unwritable cache only costs recomputation
    return GroundTruthSet(classes, settings, key, seconds, cached=False)


#: Ray origins move this fraction of the mesh box diagonal along the normal (self-hit guard).
RAY_ORIGIN_OFFSET = 1e-5


# -- first bounce ------------------------------------------------------------------------------
#: Version of the first-bounce sampling code; part of its cache key.
BOUNCE_VERSION = 1


@dataclass
class BounceTruth:
    """One-bounce light from a Lambertian model at receivers, per unit albedo and light.

    Radiometry. A ray from receiver ``p`` (unit normal ``n``) along ``w`` that ends on the model
    at ``q`` (normal ``m`` on the side it meets) brings the radiance ``L(q) = (rho / pi) E(q)`` of
    a Lambertian surface of albedo ``rho``, where ``E(q) = E_sun max(0, m.l) S(q) + E_sky V(q)``:
    ``S`` is 1 where a shadow ray from ``q`` toward the light escapes, and ``V(q)`` the fraction
    of ``q``'s cosine-weighted hemisphere that reaches the sky (not blocked by the model, and above
    the ground plane, which blocks everything below ``p``'s horizon). With cosine-weighted rays
    (pdf ``max(0, n.w) / pi``) the irradiance ``integral of L max(0, n.w) dw`` is estimated by
    ``pi * mean(L)``, so the one-bounce irradiance at ``p`` is

        E_bounce = rho * (E_sun * sun + E_sky * sky),
        sun = mean over rays of [hit] max(0, m.l) S(q),   sky = mean of [hit] V(q),

    and ``occlusion = mean of [hit]`` is the AO term. ``E_sun`` is the light's irradiance on a
    surface facing it, ``E_sky`` the sky's on an open upward surface (``pi`` times its radiance).
    The ground's own reflected light (a second bounce) is left out.

    ``points``, ``normals`` (N, 3); ``occlusion``, ``sun``, ``sky`` (N,) and their standard
    errors (from two independent stratified halves of the rays).
    """

    points: np.ndarray
    normals: np.ndarray
    occlusion: np.ndarray
    sun: np.ndarray
    sky: np.ndarray
    sun_stderr: np.ndarray
    sky_stderr: np.ndarray

    def indirect(self, albedo: float, sun_irradiance: float, sky_irradiance: float) -> np.ndarray:
        """The receivers' indirect irradiance (N,): the open sky plus the model's first bounce,
        ``E_sky (1 - occlusion) + albedo (E_sun sun + E_sky sky)``."""
        return sky_irradiance * (1.0 - self.occlusion) + self.bounce(albedo, sun_irradiance, sky_irradiance)

    def bounce(self, albedo: float, sun_irradiance: float, sky_irradiance: float) -> np.ndarray:
        """The first bounce alone (N,): ``albedo (E_sun sun + E_sky sky)``."""
        return albedo * (sun_irradiance * self.sun + sky_irradiance * self.sky)


def _first_hits(intersector, origins: np.ndarray, directions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Triangle index (N,) of each ray's first hit (-1: none) and its distance (N,)."""
    tri, ray, where = intersector.intersects_id(origins, directions, multiple_hits=False, return_locations=True)
    index = np.full(len(origins), -1, dtype=np.int64)
    dist = np.full(len(origins), np.inf)
    index[ray] = tri
    dist[ray] = np.einsum("ij,ij->i", where - origins[ray], directions[ray])
    return index, dist


def first_bounce(intersector, mesh: Mesh, points: np.ndarray, normals: np.ndarray, light: np.ndarray,
                 up: np.ndarray, rays: int = 512, sky_rays: int = 4, seed: int = 0,
                 origin_offset: float = 0.0) -> BounceTruth:
    """Monte-Carlo one-bounce light (see :class:`BounceTruth`) at ``points`` with unit
    ``normals``; ``light`` (3,) toward the key light and ``up`` (3,) the sky's up, unit, mesh
    coordinates. ``rays`` per receiver (even), ``sky_rays`` cosine-weighted rays from each hit
    for ``V(q)``; ``origin_offset`` (mesh units) lifts receivers' ray origins off their surface.
    Rays leaving a hit start ``RAY_ORIGIN_OFFSET`` times the mesh's box diagonal off it, on the
    side the ray met. Surfaces are two-sided: a hit is lit on the side the ray meets."""
    half, n_u, n_v = stratified_halves(rays)
    if sky_rays < 1:
        raise AogpuError(f"sky rays per hit must be >= 1, got {sky_rays}")
    light = np.asarray(light, np.float64) / np.linalg.norm(light)
    up = np.asarray(up, np.float64) / np.linalg.norm(up)
    if not light @ up > 0.0:
        raise AogpuError("the key light must be above the ground plane (light . up > 0)")
    points = np.asarray(points, np.float64)
    normals = np.asarray(normals, np.float64)
    face_n = face_normals(mesh)
    hit_offset = RAY_ORIGIN_OFFSET * float(np.linalg.norm(mesh.bounds[1] - mesh.bounds[0]))
    rng = np.random.default_rng(seed)
    n = len(points)
    halves = []
    for _ in range(2):
        dirs = stratified_cosine_directions(normals, n_u, n_v, rng).reshape(-1, 3)
        origins = np.repeat(points + origin_offset * normals, half, axis=0)
        tri, dist = _first_hits(intersector, origins, dirs)
        hit = tri >= 0
        sun = np.zeros(len(dirs))
        sky = np.zeros(len(dirs))
        if hit.any():
            d = dirs[hit]
            m = face_n[tri[hit]]
            m = m * np.where(np.einsum("ij,ij->i", m, d) > 0.0, -1.0, 1.0)[:, None]  # the side met
            q = origins[hit] + dist[hit, None] * d + hit_offset * m
            cos_l = m @ light
            lit = cos_l > 0.0
            shadowed = np.zeros(len(q), bool)
            if lit.any():
                shadowed[lit] = any_hit(intersector, q[lit], np.tile(light, (int(lit.sum()), 1)))
            sun[hit] = np.where(lit & ~shadowed, cos_l, 0.0)
            sky_dirs = stratified_cosine_directions(m, 1, sky_rays, rng).reshape(-1, 3)
            q_rep = np.repeat(q, sky_rays, axis=0)
            above = sky_dirs @ up > 0.0
            open_sky = np.zeros(len(sky_dirs), bool)
            if above.any():
                open_sky[above] = ~any_hit(intersector, q_rep[above], sky_dirs[above])
            sky[hit] = open_sky.reshape(-1, sky_rays).mean(axis=1)
        halves.append((hit.reshape(n, half).mean(axis=1), sun.reshape(n, half).mean(axis=1),
                       sky.reshape(n, half).mean(axis=1)))
    (o0, s0, k0), (o1, s1, k1) = halves
    return BounceTruth(points, normals, 0.5 * (o0 + o1), 0.5 * (s0 + s1), 0.5 * (k0 + k1),
                       0.5 * np.abs(s0 - s1), 0.5 * np.abs(k0 - k1))


def bounce_ground_truth(mesh: Mesh, up: str, light: np.ndarray, count: int = 1000, rays: int = 512,
                        sky_rays: int = 4, seed: int = 0, eps: float = DEFAULT_EPS,
                        cache: Optional[Path] = None, use_cache: bool = True) -> tuple[BounceTruth, bool]:
    """:func:`first_bounce` at ``mesh``'s ground receivers (:func:`ground_receivers`), ``light``
    (3,) in mesh coordinates; from the on-disk cache when the key matches. Returns the truth
    and whether it came from the cache."""
    light = np.asarray(light, np.float64)
    settings = {"version": BOUNCE_VERSION, "mesh_sha256": mesh.digest, "up": up, "count": int(count),
                "rays": int(rays), "sky_rays": int(sky_rays), "seed": int(seed), "eps": float(eps),
                "light": [float(v) for v in light / np.linalg.norm(light)],
                "ray_origin_offset": RAY_ORIGIN_OFFSET}
    key = hashlib.sha256(json.dumps(settings, sort_keys=True).encode()).hexdigest()[:24]
    path = (cache or cache_dir()) / f"bounce-{key}.npz"
    names = ("points", "normals", "occlusion", "sun", "sky", "sun_stderr", "sky_stderr")
    if use_cache and path.is_file():
        try:
            with np.load(path, allow_pickle=False) as z:
                return BounceTruth(*(z[k] for k in names)), True
        except (OSError, ValueError, KeyError):
            pass  # a damaged cache entry is recomputed and replaced
    points, normals = ground_receivers(mesh, up, count, seed, eps)
    diag = float(np.linalg.norm(mesh.bounds[1] - mesh.bounds[0]))
    truth = first_bounce(embree_intersector(mesh), mesh, points, normals, light, parse_up(up), rays, sky_rays,
                         seed=seed * 101 + 7, origin_offset=RAY_ORIGIN_OFFSET * diag)
    if use_cache:
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            with atomic_path(path, suffix=".npz") as tmp:
                np.savez_compressed(tmp, **{k: getattr(truth, k) for k in names})
        except (OSError, AogpuError):
            pass  # an unwritable cache only costs recomputation
    return truth, False
