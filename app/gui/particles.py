"""Particles tab state: which template to build (seed, cluster kind, stalk, uploaded mesh), its
size and filling settings, the built template with its quality report, and the mixture composer.
Plain Python over `shapes`; nothing here imports viser.

An upload is size-limited and validated (shapes.load_mesh -> shapes.check_mesh) before it
replaces the mesh in use; a rejected file leaves the previous one.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import PurePath

import numpy as np
import pandas as pd

import shapes
from shapes.meshes import LENGTH_UNITS_M, MESH_FILE_TYPES

COMPONENTS = ("seed", "cluster", "stalk", "mesh")
MAX_MESH_BYTES = 8 * 1024 * 1024
GUI_SURFACE_SAMPLES = 4000  # quality-report samples: quick enough to recompute on every change


@dataclass(frozen=True)
class TemplateSettings:
    component: str = "seed"
    cluster_kind: str = "cuboid"
    size_mm: float | None = None          # cluster geometric-mean size; None: the paper's 8 mm
    grid_cells: int | None = None         # None: the paper's 30
    smoothing: float | None = None        # None: the paper's per kind
    min_radius_mm: float | None = None    # None: the paper's 0
    max_spheres: int | None = None
    stalk_length_mm: float = 30.0
    stalk_diameter_mm: float = 3.0
    seed_rng: int | None = None           # a seed sampled from the measured axes; None: the 0.75 mm model sphere
    mesh_density_kg_m3: float | None = None

    def validate(self) -> None:
        if self.component not in COMPONENTS:
            raise ValueError(f"component {self.component!r}: choose one of {', '.join(COMPONENTS)}")
        if self.component == "cluster" and self.cluster_kind not in shapes.CLUSTER_KINDS:
            raise ValueError(f"cluster kind {self.cluster_kind!r}: choose one of {', '.join(shapes.CLUSTER_KINDS)}")
        if self.grid_cells is not None and not (4 <= self.grid_cells <= 80):
            raise ValueError(f"grid cells {self.grid_cells}: choose 4 to 80 per axis (the paper used 30)")
        if self.smoothing is not None and self.smoothing < 1:
            raise ValueError(f"smoothing {self.smoothing}: must be >= 1")


@dataclass
class MixtureSettings:
    n_particles: int = 1000
    component_fractions: dict = field(default_factory=lambda: {"seed": 0.8, "cluster": 0.15, "stalk": 0.05})
    cluster_kind_fractions: dict = field(default_factory=lambda: {k: 0.25 for k in shapes.CLUSTER_KINDS})
    rng_seed: int = 0


def _normalised(fractions: dict, names, what: str) -> dict:
    vals = {k: float(fractions.get(k, 0.0)) for k in names}
    if any(v < 0 or not np.isfinite(v) for v in vals.values()):
        raise ValueError(f"{what} fractions must be >= 0, got {vals}")
    total = sum(vals.values())
    if total <= 0:
        raise ValueError(f"give at least one {what} a fraction above 0")
    return {k: v / total for k, v in vals.items()}


class ParticlesModel:
    def __init__(self):
        self.data = shapes.load_shape_data()
        self.settings = TemplateSettings()
        self.mesh = None
        self.mesh_name: str | None = None
        self.template: shapes.ParticleTemplate | None = None
        self.report: shapes.QualityReport | None = None
        self.mixture = MixtureSettings()
        self.population: shapes.Population | None = None

    # ---- settings ------------------------------------------------------------------------
    def update(self, **changes) -> TemplateSettings:
        new = replace(self.settings, **changes)
        new.validate()
        self.settings = new
        return new

    def upload_mesh(self, filename: str, content: bytes, units: str = "mm") -> str:
        """Check an uploaded STL/OBJ/PLY (size, type, closed, outward, particle-sized) and keep it."""
        if len(content) > MAX_MESH_BYTES:
            raise ValueError(f"{filename} is {len(content) / 2**20:.1f} MiB; upload a mesh of at most "
                             f"{MAX_MESH_BYTES >> 20} MiB (decimate it first: the filling grid does not resolve "
                             "finer detail)")
        if not content:
            raise ValueError(f"{filename} is empty")
        suffix = PurePath(filename).suffix.lower().lstrip(".")
        if suffix not in MESH_FILE_TYPES:
            raise ValueError(f"{filename}: upload a {', '.join(MESH_FILE_TYPES)} file")
        if units not in LENGTH_UNITS_M:
            raise ValueError(f"unit {units!r}: choose one of {', '.join(LENGTH_UNITS_M)}")
        mesh = shapes.load_mesh(content, file_type=suffix, units=units)  # raises ValueError with the fix to make
        self.mesh, self.mesh_name = mesh, filename
        self.settings = replace(self.settings, component="mesh")
        return (f"{filename}: {len(mesh.faces)} faces, {np.max(mesh.extents) * 1e3:.3g} mm across, "
                f"volume {mesh.volume * 1e9:.4g} mm³")

    # ---- building ------------------------------------------------------------------------
    def build(self) -> shapes.ParticleTemplate:
        s = self.settings
        s.validate()
        mm = lambda v: None if v is None else float(v) * 1e-3
        if s.component == "seed":
            t = shapes.seed_template(rng_seed=s.seed_rng, data=self.data)
        elif s.component == "cluster":
            t = shapes.cluster_template(s.cluster_kind, size_m=mm(s.size_mm), grid_cells=s.grid_cells,
                                        smoothing=s.smoothing, min_radius_m=mm(s.min_radius_mm),
                                        max_spheres=s.max_spheres, data=self.data)
        elif s.component == "stalk":
            t = shapes.stalk_template(mm(s.stalk_length_mm), mm(s.stalk_diameter_mm), data=self.data)
        else:
            if self.mesh is None:
                raise ValueError("no mesh uploaded yet: upload a closed STL, OBJ or PLY first")
            density = s.mesh_density_kg_m3 or self.data.density_kg_m3["cluster"]
            t = shapes.mesh_template(self.mesh, density, grid_cells=s.grid_cells,
                                     smoothing=1.0 if s.smoothing is None else s.smoothing,
                                     min_radius_m=mm(s.min_radius_mm), max_spheres=s.max_spheres,
                                     name=f"mesh/{self.mesh_name}", data=self.data)
        report = shapes.quality_report(t, surface_samples=GUI_SURFACE_SAMPLES)
        self.template, self.report = t, report
        return t

    def report_rows(self) -> pd.DataFrame:
        """The quality report as (quantity, value) rows for the panel."""
        if self.report is None:
            return pd.DataFrame(columns=["quantity", "value"])
        r = self.report.to_dict()
        rows = self.report.summary_rows()
        rows += [(f"build: {k}", v if not isinstance(v, float) else f"{v:.4g}") for k, v in r["build"].items()
                 if k not in ("aspect_source", "radius_source")]
        return pd.DataFrame(rows, columns=["quantity", "value"])

    # ---- mixture -------------------------------------------------------------------------
    def compose_mixture(self, n_particles: int | None = None, component_fractions: dict | None = None,
                        cluster_kind_fractions: dict | None = None, rng_seed: int | None = None) -> pd.DataFrame:
        """Sample a population (component and kind fractions by number; sizes over the measured
        ranges) and return its table: key, count, number fraction, mean and range of the scale."""
        m = self.mixture
        n = int(m.n_particles if n_particles is None else n_particles)
        if not (1 <= n <= 1_000_000):
            raise ValueError(f"mixture of {n} particles: choose 1 to 1000000")
        comp = _normalised(component_fractions or m.component_fractions, ("seed", "cluster", "stalk"), "component")
        kinds = _normalised(cluster_kind_fractions or m.cluster_kind_fractions, shapes.CLUSTER_KINDS, "cluster kind")
        seed = int(m.rng_seed if rng_seed is None else rng_seed)
        ranges = shapes.measured_ranges_uniform(self.data)
        spec = shapes.MixtureSpec(component_fractions=comp, cluster_kind_fractions=kinds,
                                  cluster_size=ranges["cluster_size"], stalk_length=ranges["stalk_length"],
                                  stalk_diameter=ranges["stalk_diameter"])
        pop = shapes.sample_population(n, spec, seed, self.data)
        self.mixture = MixtureSettings(n, comp, kinds, seed)
        self.population = pop
        rows = []
        groups = {}
        for key, scale in zip(pop.keys, pop.scales):
            name = key.split("/ld=")[0] if key.startswith("stalk/") else key
            groups.setdefault(name, []).append(scale)
        for name, sc in sorted(groups.items()):
            sc = np.asarray(sc)
            rows.append({"key": name, "count": len(sc), "number fraction": len(sc) / max(n, 1),
                         "scale mean": float(sc.mean()), "scale min": float(sc.min()), "scale max": float(sc.max())})
        return pd.DataFrame(rows)
