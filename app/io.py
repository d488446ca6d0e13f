"""Files a user can open elsewhere: pile snapshots as legacy VTK or PLY point sets (ParaView)."""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np


SNAPSHOT_SUFFIXES = (".vtk", ".ply", ".npz")


def check_output_path(path: str | Path, what: str, suffixes: tuple[str, ...] | None = None) -> Path:
    """Refuse, before anything is computed, an output file that could not be written there."""
    path = Path(path)
    if suffixes is not None and path.suffix.lower() not in suffixes:
        raise ValueError(f"{what} {path}: use a {', '.join(suffixes[:-1])} or {suffixes[-1]} file name")
    folder = path.parent
    if not folder.is_dir():
        raise ValueError(f"{what} {path}: the folder {folder} does not exist; create it first")
    if not os.access(folder, os.W_OK):
        raise ValueError(f"{what} {path}: the folder {folder} is not writable")
    return path


def write_snapshot(path: str | Path, positions_m: np.ndarray, radii_m: np.ndarray) -> Path:
    path = Path(path)
    x = np.asarray(positions_m, dtype=np.float64)
    r = np.asarray(radii_m, dtype=np.float64)
    suffix = path.suffix.lower()
    if suffix == ".npz":
        np.savez_compressed(path, positions_m=x, radii_m=r)
    elif suffix == ".vtk":
        lines = ["# vtk DataFile Version 3.0", "reposelab pile snapshot (SI units)", "ASCII", "DATASET POLYDATA",
                 f"POINTS {len(x)} double"]
        lines += [f"{p[0]:.9g} {p[1]:.9g} {p[2]:.9g}" for p in x]
        lines += [f"VERTICES {len(x)} {2 * len(x)}"] + [f"1 {i}" for i in range(len(x))]
        lines += [f"POINT_DATA {len(x)}", "SCALARS radius double 1", "LOOKUP_TABLE default"]
        lines += [f"{v:.9g}" for v in r]
        path.write_text("\n".join(lines) + "\n")
    elif suffix == ".ply":
        header = ["ply", "format ascii 1.0", f"element vertex {len(x)}", "property double x", "property double y",
                  "property double z", "property double radius", "end_header"]
        body = [f"{p[0]:.9g} {p[1]:.9g} {p[2]:.9g} {v:.9g}" for p, v in zip(x, r)]
        path.write_text("\n".join(header + body) + "\n")
    else:
        check_output_path(path, "snapshot", SNAPSHOT_SUFFIXES)  # raises: the suffix is not one of ours
    return path
