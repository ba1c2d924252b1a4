"""experiments.install_bench: what an extra adds, from the installed project's own metadata (no network here)."""

from __future__ import annotations

from pathlib import Path

import pytest

from experiments import install_bench


def test_an_extras_requirements_come_from_the_metadata_with_the_projects_own_extras_expanded() -> None:
    jax = install_bench.extra_requirements("jax")
    rl = install_bench.extra_requirements("rl")
    assert jax[: len(rl)] == rl  # gc-env[rl] first, expanded
    assert "sbx-rl==0.28.0" in jax and not any(r.startswith("gc-env") for r in jax)
    every = install_bench.extra_requirements("all")
    assert set(rl) <= set(every) and len(every) == len(set(every))
    with pytest.raises(ValueError, match="no extra 'nope'"):
        install_bench.extra_requirements("nope")


def test_tree_size_and_the_note(tmp_path: Path) -> None:
    (tmp_path / "a").mkdir()
    (tmp_path / "a" / "x.bin").write_bytes(b"0" * 1000)
    (tmp_path / "y.txt").write_text("abc")
    assert install_bench.tree_size(tmp_path) == 1003
    note = install_bench.markdown(
        {"extra": "jax", "requirements": ["jax==1"], "packages": {"jax": "1", "Absl": "2"}, "bytes": 3 * 2**20,
         "seconds": 12.4, "python": "3.11.7", "finished": "2026-12-18 10:00 UTC"}
    )  # fmt: skip
    assert note.startswith("Written by `python -m experiments.bench --install-extra jax`")
    assert "**3 MiB**" in note and "**12 s**" in note and "2 packages: Absl 2, jax 1." in note
