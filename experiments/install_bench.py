"""What an optional extra adds to an installed project: its packages, their size on disk and the install's time.

    python -m experiments.bench --install-extra jax      # writes results/install/install-jax.{md,json}

A fresh virtual environment sees the running interpreter's packages (a ``.pth`` file adds their site-packages), so
pip installs only what the extra adds on top of the project as installed here.  The size is what the install added
to the new environment's site-packages (the sum of its files' sizes), the time pip's wall time with no cache
(downloads included).  It needs the package index.
"""

from __future__ import annotations

import importlib.metadata
import json
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

__all__ = ["extra_requirements", "markdown", "measure", "tree_size"]

PROJECT = "gc-env"


def extra_requirements(extra: str, project: str = PROJECT) -> list[str]:
    """The requirements of the installed project's extra ``extra`` (its metadata), with the project's own extras it
    names (``gc-env[rl]``) expanded, in order, without repeats."""
    extras = importlib.metadata.metadata(project).get_all("Provides-Extra") or []
    if extra not in extras:
        raise ValueError(f"the project has no extra {extra!r}; it has {sorted(extras)}")
    out: list[str] = []
    for line in importlib.metadata.requires(project) or []:
        req, _, marker = line.partition(";")
        if re.fullmatch(rf"""\s*extra\s*==\s*["']{re.escape(extra)}["']\s*""", marker) is None:
            continue
        own = re.fullmatch(rf"{re.escape(project)}\[([\w,\s-]+)\]", req.strip())
        nested = [x for e in own.group(1).split(",") for x in extra_requirements(e.strip(), project)] if own else []
        for r in nested or [req.strip()]:
            if r not in out:
                out.append(r)
    return out


def tree_size(path: Path) -> int:
    """Bytes of the regular files under ``path``."""
    return sum(f.stat().st_size for f in path.rglob("*") if f.is_file() and not f.is_symlink())


def _packages(python: Path, site: Path) -> dict[str, str]:
    listing = subprocess.check_output([str(python), "-m", "pip", "list", "--path", str(site), "--format", "json"], text=True)
    return {p["name"]: p["version"] for p in json.loads(listing)}


def measure(extra: str) -> dict[str, Any]:
    """Install the extra's requirements into a fresh venv on top of this interpreter's packages; what it added."""
    requirements = extra_requirements(extra)
    parents = [p for p in sys.path if p.endswith("site-packages")]
    with tempfile.TemporaryDirectory() as tmp:
        venv = Path(tmp) / "venv"
        subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
        python = venv / "bin" / "python"
        site = Path(
            subprocess.check_output([str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"], text=True)
            .strip()
        )  # fmt: skip
        # site.addsitedir also runs the parents' .pth files (the project's editable install is one)
        (site / "_installed_project.pth").write_text(
            "".join(f"import site; site.addsitedir({p!r})\n" for p in parents)
        )
        before, size0 = _packages(python, site), tree_size(site)
        start = time.perf_counter()
        subprocess.run([str(python), "-m", "pip", "install", "--quiet", "--no-cache-dir", *requirements], check=True)
        seconds = time.perf_counter() - start
        added = {k: v for k, v in _packages(python, site).items() if k not in before}
        size = tree_size(site) - size0
    return {
        "extra": extra,
        "requirements": requirements,
        "packages": added,
        "bytes": size,
        "seconds": round(seconds, 1),
        "python": sys.version.split()[0],
        "finished": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
    }


def markdown(r: dict[str, Any]) -> str:
    names = ", ".join(f"{k} {v}" for k, v in sorted(r["packages"].items(), key=lambda kv: kv[0].lower()))
    return (
        f"Written by `python -m experiments.bench --install-extra {r['extra']}` ({r['finished']}, Python {r['python']}): "
        f"`pip install --no-cache-dir {' '.join(r['requirements'])}` into a fresh virtual environment that sees the "
        f"project's installed packages added **{r['bytes'] / 2**20:.0f} MiB** to its site-packages in "
        f"**{r['seconds']:.0f} s** of wall time, downloads included; {len(r['packages'])} packages: {names}."
    )


def run(extra: str, out: Path) -> str:
    result = measure(extra)
    out.mkdir(parents=True, exist_ok=True)
    (out / f"install-{extra}.json").write_text(json.dumps(result, indent=2) + "\n")
    text = markdown(result)
    (out / f"install-{extra}.md").write_text(text + "\n")
    return text
