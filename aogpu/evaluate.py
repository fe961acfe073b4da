"""The AO term of a volume at surface points: the numpy mirror of ``shaders/lib/ao_volume.glsl``.

Every function here follows its GLSL namesake line by line (same branches, same guards), so
``AOVolume.occlusion`` and a renderer agree; a GPU test holds them within 1e-5.
"""

from __future__ import annotations

from typing import Optional

import numpy as np

#: The form factors ``AO_FORM_FACTOR`` selects in GLSL, by name; the index is the GLSL value
#: (``AO_FORM_FACTOR_EXACT`` 0, ``AO_FORM_FACTOR_FAST`` 1).
FORM_FACTORS = ("exact", "fast")

#: Default ``AO_BORDER_FADE_TEXELS``: the term fades to 0 over this many texels at the faces.
DEFAULT_BORDER_FADE_TEXELS = 3.0

#: Default ``AO_NORMAL_OFFSET_TEXELS``: the volume is read this many texels out along the normal.
#: 0: the default bake leaves each cell's own seed out, so reading at the point shows no
#: self-occlusion, and an offset of 1 texel measured worse (BENCHMARKS.md, accuracy).
DEFAULT_NORMAL_OFFSET_TEXELS = 0.0


def small_cap_form_factor(cos_theta: np.ndarray, cos_alpha: np.ndarray) -> np.ndarray:
    """Horizon-clipped form factor of caps of half-angle alpha <= pi/2 (``cos_alpha >= 0``)."""
    cos_theta = np.asarray(cos_theta, dtype=np.float64)
    cos_alpha = np.asarray(cos_alpha, dtype=np.float64)
    sin2_alpha = np.maximum(1.0 - cos_alpha * cos_alpha, 0.0)
    sin_alpha = np.sqrt(sin2_alpha)
    above = cos_theta >= sin_alpha
    below = cos_theta <= -sin_alpha
    with np.errstate(divide="ignore", invalid="ignore"):
        sin_theta = np.sqrt(np.maximum(1.0 - cos_theta * cos_theta, 1e-12))
        x = cos_alpha / sin_alpha
        y = np.clip(-x * cos_theta / sin_theta, -1.0, 1.0)
        sqrt_y = np.sqrt(1.0 - y * y)
        sin_theta_sqrt_y = sin_theta * sqrt_y
        ff = (cos_theta * np.arctan2(sqrt_y, y) - x * sin_theta_sqrt_y) * sin2_alpha + np.arctan2(sin_theta_sqrt_y, x)
        partial = np.clip(ff / np.pi, 0.0, 1.0)
    return np.where(above, cos_theta * sin2_alpha, np.where(below, 0.0, partial))


def small_cap_form_factor_fast(cos_theta: np.ndarray, cos_alpha: np.ndarray) -> np.ndarray:
    """``aoSmallCapFormFactorFast``: UE4's horizon wrap blended toward the chord in the band
    ``|cos_theta| < sin_alpha``, exact outside it; within 0.0136 of :func:`small_cap_form_factor`."""
    cos_theta = np.asarray(cos_theta, dtype=np.float64)
    cos_alpha = np.asarray(cos_alpha, dtype=np.float64)
    sin2_alpha = np.maximum(1.0 - cos_alpha * cos_alpha, 0.0)
    sin_alpha = np.sqrt(sin2_alpha)
    above = cos_theta >= sin_alpha
    below = cos_theta <= -sin_alpha
    u = 1.0 - cos_alpha
    t = u * u * np.sqrt(np.maximum(u, 0.0))
    h = cos_theta + sin_alpha
    chord = 0.5 * h
    with np.errstate(divide="ignore", invalid="ignore"):  # sin_alpha = 0 only where unused
        wrap = h * h / (4.0 * sin_alpha)
        partial = np.clip(sin2_alpha * (wrap * (1.0 - t) + chord * t), 0.0, 1.0)
    return np.where(above, cos_theta * sin2_alpha, np.where(below, 0.0, partial))


def _small_cap(form_factor: str):
    if form_factor == "exact":
        return small_cap_form_factor
    if form_factor == "fast":
        return small_cap_form_factor_fast
    raise ValueError(f"form_factor must be one of {', '.join(FORM_FACTORS)}, not {form_factor!r}")


def cap_form_factor(cos_theta: np.ndarray, cos_alpha: np.ndarray, form_factor: str = "exact") -> np.ndarray:
    """Horizon-clipped form factor of any cap; caps above a hemisphere use the complement.

    ``form_factor`` is ``"exact"`` or ``"fast"``, like GLSL's ``AO_FORM_FACTOR``.
    """
    small_cap = _small_cap(form_factor)
    cos_theta = np.asarray(cos_theta, dtype=np.float64)
    cos_alpha = np.asarray(cos_alpha, dtype=np.float64)
    small = cos_alpha >= 0.0
    return np.where(
        small,
        small_cap(cos_theta, np.where(small, cos_alpha, 0.0)),
        1.0 - small_cap(-cos_theta, np.where(small, 0.0, -cos_alpha)),
    )


def directed_occlusion(dsa: np.ndarray, normals: np.ndarray, form_factor: str = "exact") -> np.ndarray:
    """Occlusion (N,) of directed solid angles ``dsa`` (N, 4) seen along ``normals`` (N, 3)."""
    dsa = np.asarray(dsa, dtype=np.float64)
    n = np.asarray(normals, dtype=np.float64)
    w = np.clip(dsa[..., 3], 0.0, 1.0)
    length = np.linalg.norm(dsa[..., :3], axis=-1)
    nlen = np.linalg.norm(n, axis=-1)
    degenerate = (length <= 0.0) | (nlen <= 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        directionality = np.minimum(np.where(w > 0, length / w, 0.0), 1.0)
        cos_theta = np.clip(np.sum(dsa[..., :3] * n, axis=-1) / (length * nlen), -1.0, 1.0)
    cos_theta = np.where(degenerate, 0.0, cos_theta)
    cap = cap_form_factor(cos_theta, 1.0 - 2.0 * w, form_factor)
    mixed = w + (cap - w) * directionality
    return np.where(w <= 0.0, 0.0, np.where(degenerate, w, mixed))


def sample_trilinear(data: np.ndarray, uvw: np.ndarray) -> np.ndarray:
    """GL_LINEAR / CLAMP_TO_EDGE sampling of ``data`` (nz, ny, nx, C) at ``uvw`` (N, 3) in [0, 1]."""
    data = np.asarray(data, dtype=np.float64)
    nz, ny, nx = data.shape[:3]
    size = np.array([nx, ny, nz], dtype=np.float64)
    t = np.asarray(uvw, dtype=np.float64) * size - 0.5
    i0 = np.floor(t)
    f = t - i0
    i0 = i0.astype(np.int64)
    out = np.zeros((len(t), data.shape[3]), dtype=np.float64)
    limit = np.array([nx - 1, ny - 1, nz - 1])
    for corner in range(8):
        step = np.array([(corner >> a) & 1 for a in range(3)])
        idx = np.clip(i0 + step, 0, limit)
        weight = np.prod(np.where(step == 1, f, 1.0 - f), axis=1)
        out += weight[:, None] * data[idx[:, 2], idx[:, 1], idx[:, 0]]
    return out


def border_fade(uvw: np.ndarray, size: np.ndarray,
                width: float = DEFAULT_BORDER_FADE_TEXELS) -> np.ndarray:
    """``aoBorderFade``: (N,) weights, 1 inside and smoothstep down to 0 at the faces over
    ``width`` texels. ``uvw`` (N, 3) in [0, 1]; ``size`` (3,) the texture size (nx, ny, nz)."""
    uvw = np.asarray(uvw, dtype=np.float64).reshape(-1, 3)
    if width <= 0.0:
        return np.ones(len(uvw))
    d = np.minimum(uvw, 1.0 - uvw) * np.asarray(size, dtype=np.float64)
    t = np.clip(d.min(axis=1) / width, 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


def normal_offset(normals: np.ndarray, size: np.ndarray,
                  texels: float = DEFAULT_NORMAL_OFFSET_TEXELS) -> np.ndarray:
    """``aoNormalOffset``: uvw steps (N, 3), ``texels`` along the unit normals (N, 3), per axis
    in that axis' texels; zero for zero normals. ``size`` (3,) is (nx, ny, nz)."""
    n = np.asarray(normals, dtype=np.float64).reshape(-1, 3)
    length = np.linalg.norm(n, axis=1, keepdims=True)
    with np.errstate(divide="ignore", invalid="ignore"):
        step = np.where(length > 0.0, (texels / length) * n / np.asarray(size, dtype=np.float64), 0.0)
    return step


def volume_occlusion_local(data: np.ndarray, uvw: np.ndarray, normals: np.ndarray,
                           form_factor: str = "exact",
                           border_fade_texels: float = DEFAULT_BORDER_FADE_TEXELS,
                           normal_offset_texels: float = DEFAULT_NORMAL_OFFSET_TEXELS) -> np.ndarray:
    """``aoVolumeOcclusionLocal``: AO term (N,) at volume coordinates ``uvw`` (N, 3) with
    ``normals`` (N, 3) in mesh space; 0 outside [0, 1]^3 (NaN counts as outside)."""
    uvw = np.asarray(uvw, dtype=np.float64).reshape(-1, 3)
    normals = np.asarray(normals, dtype=np.float64).reshape(-1, 3)
    if len(uvw) != len(normals):
        raise ValueError(f"points and normals differ in length: {len(uvw)} vs {len(normals)}")
    inside = np.all((uvw >= 0.0) & (uvw <= 1.0), axis=1)
    out = np.zeros(len(uvw), dtype=np.float64)
    if inside.any():
        nz, ny, nx = data.shape[:3]
        size = (nx, ny, nz)
        fade = border_fade(uvw[inside], size, border_fade_texels)
        at = uvw[inside] + normal_offset(normals[inside], size, normal_offset_texels)
        occ = directed_occlusion(sample_trilinear(data, at), normals[inside], form_factor)
        out[inside] = np.where(fade <= 0.0, 0.0, fade * occ)
    return out


def volume_occlusion(data: np.ndarray, bounds: np.ndarray, points: np.ndarray,
                     normals: np.ndarray, form_factor: str = "exact",
                     border_fade_texels: float = DEFAULT_BORDER_FADE_TEXELS,
                     normal_offset_texels: float = DEFAULT_NORMAL_OFFSET_TEXELS) -> np.ndarray:
    """AO term (N,) at ``points`` (N, 3) with ``normals`` (N, 3), both in mesh coordinates.

    ``data`` is a volume's (nz, ny, nx, 4) array and ``bounds`` its (2, 3) box; points outside
    the box get 0, like ``aoVolumeOcclusionLocal`` (border fade and normal offset included).
    """
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    bounds = np.asarray(bounds, dtype=np.float64)
    uvw = (points - bounds[0]) / (bounds[1] - bounds[0])
    return volume_occlusion_local(data, uvw, normals, form_factor, border_fade_texels,
                                  normal_offset_texels)


def uvw_matrix(bounds: np.ndarray) -> np.ndarray:
    """(4, 4) matrix taking mesh coordinates to a volume's uvw in [0, 1]^3 (column vectors)."""
    bounds = np.asarray(bounds, dtype=np.float64)
    extent = bounds[1] - bounds[0]
    m = np.eye(4)
    m[:3, :3] = np.diag(1.0 / extent)
    m[:3, 3] = -bounds[0] / extent
    return m


def object_normals(world_to_volume: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """``aoObjectNormal``: world normals (N, 3) into the volume's mesh space, unnormalised.

    Exact (up to length) when ``world_to_volume`` is ``uvw_matrix @ inverse(model)`` for a
    model matrix of rotation, uniform scale and translation.
    """
    lin = np.asarray(world_to_volume, dtype=np.float64)[:3, :3]
    row_length = np.linalg.norm(lin, axis=1)
    ln = np.asarray(normals, dtype=np.float64).reshape(-1, 3) @ lin.T
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(row_length > 0.0, ln / row_length, 0.0)


def volume_occlusion_world(data: np.ndarray, world_to_volume: np.ndarray, points: np.ndarray,
                           normals: np.ndarray, form_factor: str = "exact",
                           border_fade_texels: float = DEFAULT_BORDER_FADE_TEXELS,
                           normal_offset_texels: float = DEFAULT_NORMAL_OFFSET_TEXELS) -> np.ndarray:
    """``aoVolumeOcclusion``: AO term (N,) at world ``points`` (N, 3) with world ``normals``
    (N, 3); ``world_to_volume`` (4, 4) maps world space to uvw (column vectors)."""
    m = np.asarray(world_to_volume, dtype=np.float64)
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    uvw = points @ m[:3, :3].T + m[:3, 3]
    return volume_occlusion_local(data, uvw, object_normals(m, normals), form_factor,
                                  border_fade_texels, normal_offset_texels)


# -- the first bounce: the numpy mirror of shaders/lib/ao_bounce.glsl -------------------------
#: The lobes ``AO_BOUNCE_LOBE`` selects in GLSL, by name; the index is the GLSL value
#: (``AO_BOUNCE_LOBE_SPHERE`` 0, ``AO_BOUNCE_LOBE_CLAMPED`` 1). The first is the default.
BOUNCE_LOBES = ("sphere", "clamped")


def _check_lobe(lobe: str) -> None:
    if lobe not in BOUNCE_LOBES:
        raise ValueError(f"bounce lobe must be one of {', '.join(BOUNCE_LOBES)}, not {lobe!r}")


def bounce_sun_lobe(c: np.ndarray, lobe: str = "sphere") -> np.ndarray:
    """``aoBounceSunLobe``: mean of ``max(0, m.l)`` over the visible side's normals, from
    ``c = v.l``. ``sphere``: a Lambertian sphere's phase law ``2/(3 pi) (sin a + (pi - a) cos a)``;
    ``clamped``: ``max(0, c)``."""
    _check_lobe(lobe)
    c = np.clip(np.asarray(c, dtype=np.float64), -1.0, 1.0)
    if lobe == "clamped":
        return np.maximum(c, 0.0)
    s = np.sqrt(np.maximum(1.0 - c * c, 0.0))
    a = np.arctan2(s, c)
    return (2.0 / (3.0 * np.pi)) * (s + (np.pi - a) * c)


def bounce_sky_lobe(c: np.ndarray, lobe: str = "sphere") -> np.ndarray:
    """``aoBounceSkyLobe``: mean of ``(1 + m.up) / 2`` over the visible side's normals, from
    ``c = v.up`` (``sphere``: ``1/2 + c/3``; ``clamped``: ``(1 + c) / 2``)."""
    _check_lobe(lobe)
    c = np.clip(np.asarray(c, dtype=np.float64), -1.0, 1.0)
    return 0.5 + 0.5 * c if lobe == "clamped" else 0.5 + c / 3.0


def _rows(v: np.ndarray, n: int) -> np.ndarray:
    return np.broadcast_to(np.asarray(v, dtype=np.float64).reshape(-1, 3), (n, 3))


def directed_bounce_lobes(dsa: np.ndarray, light: np.ndarray, up: np.ndarray,
                          lobe: str = "sphere") -> np.ndarray:
    """``aoDirectedBounceLobes``: (N, 2) ``(f, g)`` for directed solid angles ``dsa`` (N, 4),
    light directions and up vectors (3,) or (N, 3) in the same space (need not be unit)."""
    _check_lobe(lobe)
    dsa = np.asarray(dsa, dtype=np.float64).reshape(-1, 4)
    n = len(dsa)
    light, up = _rows(light, n), _rows(up, n)
    w = np.clip(dsa[:, 3], 0.0, 1.0)
    length = np.linalg.norm(dsa[:, :3], axis=1)
    empty = (w <= 0.0) | (length <= 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        directionality = np.where(empty, 0.0, np.minimum(length / w, 1.0))
        v = np.where(empty[:, None], 0.0, -dsa[:, :3] / length[:, None])
        ll = np.linalg.norm(light, axis=1)
        lu = np.linalg.norm(up, axis=1)
        cl = np.where(ll > 0.0, np.sum(v * light, axis=1) / ll, 0.0)
        cu = np.where(lu > 0.0, np.sum(v * up, axis=1) / lu, 0.0)
    f = 0.25 + (bounce_sun_lobe(cl, lobe) - 0.25) * directionality
    g = 0.5 + (bounce_sky_lobe(cu, lobe) - 0.5) * directionality
    return np.stack([np.where(empty, 0.25, f), np.where(empty, 0.5, g)], axis=1)


def volume_bounce_occlusion_local(data: np.ndarray, uvw: np.ndarray, normals: np.ndarray, light: np.ndarray,
                                  up: np.ndarray, albedo, light_color, sky_color, lobe: str = "sphere",
                                  form_factor: str = "exact",
                                  border_fade_texels: float = DEFAULT_BORDER_FADE_TEXELS,
                                  normal_offset_texels: float = DEFAULT_NORMAL_OFFSET_TEXELS) -> np.ndarray:
    """``aoVolumeBounceOcclusionLocal``: (N, 4) bounce irradiance RGB and the AO term (column 3,
    equal to :func:`volume_occlusion_local`) at ``uvw`` (N, 3) with ``normals``, ``light`` and
    ``up`` in mesh space; bounce = ``albedo * occ * (light_color * f + sky_color * g * (1 - occ))``
    (derivation in the GLSL). ``albedo``, ``light_color`` (E_sun), ``sky_color`` (E_sky): RGB
    (3,) or scalars. 0 outside [0, 1]^3, the same fade and offset as the AO term."""
    uvw = np.asarray(uvw, dtype=np.float64).reshape(-1, 3)
    normals = np.asarray(normals, dtype=np.float64).reshape(-1, 3)
    if len(uvw) != len(normals):
        raise ValueError(f"points and normals differ in length: {len(uvw)} vs {len(normals)}")
    n = len(uvw)
    light, up = _rows(light, n), _rows(up, n)
    albedo, light_color, sky_color = (np.broadcast_to(np.asarray(c, np.float64), (3,)) for c in
                                      (albedo, light_color, sky_color))
    inside = np.all((uvw >= 0.0) & (uvw <= 1.0), axis=1)
    out = np.zeros((n, 4), dtype=np.float64)
    if inside.any():
        nz, ny, nx = data.shape[:3]
        size = (nx, ny, nz)
        fade = border_fade(uvw[inside], size, border_fade_texels)
        at = uvw[inside] + normal_offset(normals[inside], size, normal_offset_texels)
        dsa = sample_trilinear(data, at)
        occ = np.where(fade <= 0.0, 0.0, fade * directed_occlusion(dsa, normals[inside], form_factor))
        lobes = directed_bounce_lobes(dsa, light[inside], up[inside], lobe)
        out[inside, :3] = albedo * occ[:, None] * (light_color * lobes[:, :1]
                                                   + sky_color * (lobes[:, 1:] * (1.0 - occ[:, None])))
        out[inside, 3] = occ
    return out


def volume_bounce_local(data: np.ndarray, uvw: np.ndarray, normals: np.ndarray, light: np.ndarray,
                        up: np.ndarray, albedo, light_color, sky_color, **kwargs) -> np.ndarray:
    """``aoVolumeBounceLocal``: the bounce irradiance (N, 3) of
    :func:`volume_bounce_occlusion_local` (same arguments: ``lobe``, ``form_factor``, ...)."""
    return volume_bounce_occlusion_local(data, uvw, normals, light, up, albedo, light_color, sky_color,
                                         **kwargs)[:, :3]


def volume_bounce(data: np.ndarray, bounds: np.ndarray, points: np.ndarray, normals: np.ndarray,
                  light: np.ndarray, up: np.ndarray, albedo, light_color, sky_color, **kwargs) -> np.ndarray:
    """Bounce irradiance (N, 3) at ``points`` (N, 3) with ``normals``, in mesh coordinates, like
    :func:`volume_occlusion`; ``light`` and ``up`` are mesh-space directions. Keywords as
    :func:`volume_bounce_local` (``lobe``, ``form_factor``, border fade, normal offset)."""
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    bounds = np.asarray(bounds, dtype=np.float64)
    uvw = (points - bounds[0]) / (bounds[1] - bounds[0])
    return volume_bounce_local(data, uvw, normals, light, up, albedo, light_color, sky_color, **kwargs)


def volume_bounce_occlusion_world(data: np.ndarray, world_to_volume: np.ndarray, points: np.ndarray,
                                  normals: np.ndarray, light: np.ndarray, up: np.ndarray, albedo, light_color,
                                  sky_color, **kwargs) -> np.ndarray:
    """``aoVolumeBounceOcclusion``: (N, 4) bounce RGB and AO term at world ``points`` (N, 3) with
    world ``normals``, world ``light`` direction and ``up`` ((3,) or (N, 3))."""
    m = np.asarray(world_to_volume, dtype=np.float64)
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    n = len(points)
    uvw = points @ m[:3, :3].T + m[:3, 3]
    return volume_bounce_occlusion_local(data, uvw, object_normals(m, normals), object_normals(m, _rows(light, n)),
                                         object_normals(m, _rows(up, n)), albedo, light_color, sky_color,
                                         **kwargs)


def volume_bounce_world(data: np.ndarray, world_to_volume: np.ndarray, points: np.ndarray,
                        normals: np.ndarray, light: np.ndarray, up: np.ndarray, albedo, light_color,
                        sky_color, **kwargs) -> np.ndarray:
    """``aoVolumeBounce``: bounce irradiance (N, 3) at world ``points`` (N, 3) with world
    ``normals``, world ``light`` direction and ``up`` ((3,) or (N, 3))."""
    return volume_bounce_occlusion_world(data, world_to_volume, points, normals, light, up, albedo,
                                         light_color, sky_color, **kwargs)[:, :3]
def volume_distance(field: np.ndarray, bounds: np.ndarray, points: np.ndarray,
                    world_to_volume: Optional[np.ndarray] = None,
                    mesh_to_world: "float | np.ndarray" = 1.0) -> np.ndarray:
    """``aoVolumeDistanceScaled`` (``shaders/lib/ao_distance.glsl``): distance (N,) in world
    units at world ``points`` (N, 3) from ``field`` (nz, ny, nx) in mesh units.

    ``world_to_volume`` (4, 4) is the shader's matrix (None: the mesh's own, from ``bounds``);
    ``mesh_to_world`` the model's uniform scale (scalar or (N,)). Outside the box:
    ``max(b, d - b)``, ``b`` the world distance to the box, ``d`` the field at the nearest
    box point (a lower bound on the true distance when the mesh lies inside the box).
    """
    m = uvw_matrix(bounds) if world_to_volume is None else np.asarray(world_to_volume, dtype=np.float64)
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    uvw = p @ m[:3, :3].T + m[:3, 3]
    inside = np.clip(uvw, 0.0, 1.0)
    d = sample_trilinear(np.asarray(field, dtype=np.float64)[..., None], inside)[:, 0] * mesh_to_world
    row_length = np.linalg.norm(m[:3, :3], axis=1)
    b = np.linalg.norm((uvw - inside) / row_length, axis=1)
    return np.where(b > 0.0, np.maximum(b, d - b), d)
