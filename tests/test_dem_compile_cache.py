"""The kernels' numba cache is keyed by every file their machine code depends on
(dem/kernels/compile_cache.py): numba itself checks only the file a function is written in."""
import ast
import os
from pathlib import Path

import numba

from dem.kernels import compile_cache, forces, mesh
from dem.kernels.compile_cache import KERNEL_SOURCES, PACKAGE, keyed_cache, source_key


def _dem_imports(path: Path) -> set[str]:
    """The dem modules a file imports from, as paths relative to dem/."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("dem."):
            found.add(node.module.removeprefix("dem.").replace(".", "/") + ".py")
    return found


def test_the_key_covers_every_kernel_file_and_every_dem_module_they_import():
    kernel_files = {f"kernels/{p.name}" for p in (PACKAGE / "kernels").glob("*.py") if p.name != "__init__.py"}
    assert kernel_files <= set(KERNEL_SOURCES)
    imported = set().union(*(_dem_imports(PACKAGE / f) for f in kernel_files))
    missing = imported - set(KERNEL_SOURCES)
    assert not missing, f"kernels read {sorted(missing)}, which the cache key does not hash"


def test_a_change_to_any_one_source_file_changes_the_key(tmp_path):
    files = []
    for i in range(3):
        files.append(tmp_path / f"k{i}.py")
        files[-1].write_text(f"X{i} = 1\n")
    before = source_key(files)
    assert source_key(files) == before
    for f in files:
        text = f.read_text()
        f.write_text(text.replace("1", "2"))
        assert source_key(files) != before, f"editing {f.name} left the key unchanged"
        f.write_text(text)
    assert source_key(files) == before


def test_the_kernels_cache_in_the_folder_of_their_current_key():
    folder = compile_cache.cache_root() / (compile_cache.PREFIX + source_key())
    # the contact law is compiled into both of these from laws.py
    for kernel in (forces.pair_forces, forces.gather_walls_kick, mesh.mesh_forces):
        path = Path(kernel._cache._cache_path)
        assert folder in path.parents, f"{kernel.__name__} caches in {path}, not under {folder}"
    assert numba.config.CACHE_DIR == os.environ.get("NUMBA_CACHE_DIR", ""), "the setting was not restored"


def test_only_the_most_recently_used_folders_are_kept(tmp_path, monkeypatch):
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))
    root = compile_cache.cache_root()
    root.mkdir(parents=True)
    for i in range(compile_cache.KEEP + 3):
        old = root / f"{compile_cache.PREFIX}old{i:02d}"
        old.mkdir()
        os.utime(old, (1000.0 + i, 1000.0 + i))
    with keyed_cache() as folder:
        assert numba.config.CACHE_DIR == str(folder)
    kept = sorted(p.name for p in root.iterdir())
    assert folder.name in kept and len(kept) == compile_cache.KEEP
    newest = [f"{compile_cache.PREFIX}old{i:02d}" for i in range(compile_cache.KEEP + 3)][-(compile_cache.KEEP - 1):]
    assert set(kept) - {folder.name} == set(newest)
