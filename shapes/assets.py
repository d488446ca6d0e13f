"""Every shape number reposelab uses, read from assets/ (material card + assets/shapes/*.toml).

Nothing here is a material number: this module only finds the files, checks that what a
builder needs is there, and converts mm to m. Each field keeps the `source` string of its
asset entry so a report can say where a dimension came from.
"""
from __future__ import annotations

import tomllib
from dataclasses import dataclass, field
from pathlib import Path

ASSETS_DIR = Path(__file__).resolve().parents[1] / "assets"
DEFAULT_MATERIAL = ASSETS_DIR / "materials" / "longgu31.toml"
DEFAULT_CLUSTERS = ASSETS_DIR / "shapes" / "clusters.toml"
DEFAULT_STALKS = ASSETS_DIR / "shapes" / "stalks.toml"

CLUSTER_KINDS = ("spheroid", "cuboid", "pyramid", "ellipsoid")
MM = 1e-3


@dataclass(frozen=True)
class ClusterKind:
    """Boundary geometry of one cluster kind."""

    name: str
    shape: str  # "ellipsoid" | "box" | "frustum"
    width_over_length: float
    height_over_length: float
    top_fraction: float | None  # frustum only
    default_fill: str  # "auto" | "single_sphere"
    smoothing: float | None  # the paper's smoothing value; None where it used a single sphere
    measured_max_mm: tuple[float, float, float]  # (length, width, height) maxima
    source: str


@dataclass(frozen=True)
class ShapeData:
    """Dimensions and fill settings for the seed, cluster and stalk builders (SI units)."""

    seed_radius_m: float
    seed_axes_mean_m: tuple[float, float, float]  # length, width, height
    seed_axes_sd_m: tuple[float, float, float]
    cluster_size_m: float  # representative geometric-mean diameter R_gm
    cluster_size_range_m: tuple[float, float]
    fill_grid_cells: int
    fill_min_radius_m: float
    cluster_kinds: dict[str, ClusterKind]
    ellipsoid_subdivisions: int
    stalk_length_range_m: tuple[float, float]
    stalk_diameter_range_m: tuple[float, float]
    stalk_max_ridge_depth_fraction: float
    cylinder_sections: int
    density_kg_m3: dict[str, float]  # seed, cluster, stalk
    sources: dict[str, str] = field(default_factory=dict)


def _read(path: Path) -> dict:
    try:
        with open(path, "rb") as f:
            return tomllib.load(f)
    except FileNotFoundError:
        raise ValueError(f"asset file {path} not found; reposelab reads shape data from assets/") from None
    except tomllib.TOMLDecodeError as err:
        raise ValueError(f"asset file {path} is not valid TOML: {err}") from None


def _get(table: dict, dotted: str, path: Path):
    node = table
    for key in dotted.split("."):
        if not isinstance(node, dict) or key not in node:
            raise ValueError(f"{path} has no entry [{dotted}]; add it (with its source) or use another card")
        node = node[key]
    return node


def load_shape_data(
    material_path: str | Path | None = None,
    clusters_path: str | Path | None = None,
    stalks_path: str | Path | None = None,
) -> ShapeData:
    """Read the material card (default Longgu 31) and the shape assets into a ShapeData."""
    mp = Path(material_path) if material_path is not None else DEFAULT_MATERIAL
    cp = Path(clusters_path) if clusters_path is not None else DEFAULT_CLUSTERS
    sp = Path(stalks_path) if stalks_path is not None else DEFAULT_STALKS
    card, clusters, stalks = _read(mp), _read(cp), _read(sp)

    seed = _get(card, "shape.seed", mp)
    axes = ("length_mm", "width_mm", "height_mm")
    cl = _get(card, "shape.cluster", mp)
    smoothing = _get(cl, "fill_smoothing", mp)
    kinds = {}
    for name in CLUSTER_KINDS:
        k = _get(clusters, f"kinds.{name}", cp)
        s = smoothing.get(name)
        kinds[name] = ClusterKind(
            name=name,
            shape=str(_get(k, "shape", cp)),
            width_over_length=float(_get(k, "aspect.width_over_length", cp)),
            height_over_length=float(_get(k, "aspect.height_over_length", cp)),
            top_fraction=float(k["top_fraction"]["value"]) if "top_fraction" in k else None,
            default_fill=str(_get(k, "default_fill", cp)),
            smoothing=float(s) if isinstance(s, (int, float)) else None,
            measured_max_mm=tuple(float(_get(cl, f"{a}_max_mm.{name}", mp)) for a in ("length", "width", "height")),
            source=str(k["aspect"].get("source", "")),
        )
    stalk = _get(card, "shape.stalk", mp)
    density = {c: float(_get(card, f"materials.{c}.density_kg_m3.value", mp)) for c in ("seed", "cluster", "stalk")}
    return ShapeData(
        seed_radius_m=float(_get(seed, "model_radius_m.value", mp)),
        seed_axes_mean_m=tuple(float(_get(seed, f"{a}.mean", mp)) * MM for a in axes),
        seed_axes_sd_m=tuple(float(_get(seed, f"{a}.sd", mp)) * MM for a in axes),
        cluster_size_m=float(_get(cl, "representative_size_mm.value", mp)) * MM,
        cluster_size_range_m=tuple(float(v) * MM for v in _get(cl, "size_range_mm.value", mp)),
        fill_grid_cells=int(_get(cl, "fill_grid_cells.value", mp)),
        fill_min_radius_m=float(_get(cl, "fill_min_radius_mm.value", mp)) * MM,
        cluster_kinds=kinds,
        ellipsoid_subdivisions=int(_get(clusters, "mesh.ellipsoid_subdivisions.value", cp)),
        stalk_length_range_m=tuple(float(v) * MM for v in _get(stalk, "length_range_mm.value", mp)),
        stalk_diameter_range_m=tuple(float(v) * MM for v in _get(stalk, "diameter_range_mm.value", mp)),
        stalk_max_ridge_depth_fraction=float(_get(stalks, "chain.max_ridge_depth_fraction.value", sp)),
        cylinder_sections=int(_get(stalks, "chain.cylinder_sections.value", sp)),
        density_kg_m3=density,
        sources={
            "seed_radius": str(seed["model_radius_m"].get("source", "")),
            "cluster_size": str(cl["representative_size_mm"].get("source", "")),
            "fill": str(cl["fill_grid_cells"].get("source", "")),
            "smoothing": str(smoothing.get("source", "")),
            "stalk": str(stalk["length_range_mm"].get("source", "")),
            "material_card": str(mp),
        },
    )
