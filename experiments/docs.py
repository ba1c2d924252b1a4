"""Regenerate the results in the README and in ``docs/`` from what the commands measured: no figure is typed.

    python -m experiments.compare              # the test suite -> results/compare/test/
    python -m experiments.compare --suite validation
    python -m experiments.docs                 # -> docs/results.md, docs/images/results/, the README's headline table

The README's headline table sits between ``<!-- results:headline -->`` and ``<!-- /results:headline -->`` and is
rewritten from ``results/compare/test/results.csv``; ``docs/results.md`` holds the test suite's full summary and the
validation suite's paired table, with the figures copied beside it.
"""

from __future__ import annotations

import argparse
import csv
import os
import re
import shutil
import sys
from pathlib import Path
from typing import Any

from baselines import labels
from experiments import compare, figures
from gc_env.protocol import stats, suites, verdicts

__all__ = ["headline_table", "main", "read_rows", "replace_block"]

read_rows = compare.read_rows  # the scored rows a comparison wrote (results.csv), numbers as numbers


def story_names(rows: list[dict[str, Any]], chosen_on: list[dict[str, Any]] | None = None) -> list[str]:
    """The controllers a short table shows, as compare's figures do (:func:`experiments.compare.story`): passive, the
    paper's, the best other classical one, the best agent of each algorithm, the recommended agent
    (``sac_recommended``), the oracles; "best" on the rows of ``chosen_on`` (the validation suite's)
    where they score the controller, else on ``rows``."""
    from agents.pretrained import available, load_pretrained

    kinds = {r["controller"]: r["kind"] for r in rows}
    shipped = set(available())
    algos = {n: str(load_pretrained(n).meta.get("algo", "agent")) if n in shipped else n for n in kinds}
    ranking = compare.summarise(chosen_on) if chosen_on else None
    names = [n for n in compare.story_names(compare.summarise(rows), kinds, algos, ranking) if n in kinds]
    if compare.RECOMMENDED in kinds and compare.RECOMMENDED not in names:  # the recommended agent: always shown
        at = next((i for i, n in enumerate(names) if n.startswith("oracle")), len(names))
        names.insert(at, compare.RECOMMENDED)
    return names


#: the front page's figure's alternative text (docs/images/results/paired.png, :func:`experiments.figures.plot_paired`)
FRONT_ALT = ("Change against the paper's controller on the same cases, per story controller: RMS acceleration error, "
             "static friction and peak position, mean and 95% interval over rigs")  # fmt: skip


def headline_table(rows: list[dict[str, Any]], names: list[str] | None = None) -> str:
    """Per controller (``names``, default all, in the rows' order), in seven columns: the RMS acceleration error's
    and the static friction's cut against passive, the paired changes against the paper's controller (RMS
    acceleration error, static friction, peak position error), and the verdict, "better than the paper", with the
    reason of a no (:func:`gc_env.protocol.verdicts.verdict`).  The cases and rigs are said once, above the table; every
    interval is over rigs."""
    summary = compare.summarise(rows)
    paired = suites.paired_differences(rows, compare.PAIRED_REFERENCE)
    if names is not None:
        summary = {n: summary[n] for n in names}
    cases = len({(r["case"], r["plant"]) for r in rows})
    rigs = len({r["plant"] for r in rows})
    lines = [
        f"{cases} cases on {rigs} rigs; mean [95% interval over rigs]; \"vs the paper\": the change against the "
        "paper's controller on the same cases (negative is better).",
        "",
        "| controller | RMS acc. error cut vs passive | static friction cut vs passive | RMS acc. error vs the paper "
        "| static friction vs the paper | peak position vs the paper | better than the paper? |",
        "|---|---|---|---|---|---|---|",
    ]
    for name, cols in summary.items():
        if name in paired:
            d = paired[name]
            pa, pf, pp = verdicts.signed(d["acc"]), verdicts.signed(d["friction"], 1, 4, " N"), verdicts.signed(d["position"])
            b = suites.judge(rows, d, name, compare.PAIRED_REFERENCE).text()
        else:
            pa = pf = pp = "(reference)"
            b = ""
        acc = "(reference)" if name == labels.PASSIVE else verdicts.reduction(cols["acc_reduction"])
        fric = "(reference)" if name == labels.PASSIVE else verdicts.reduction(cols["friction_reduction"])
        lines.append(f"| {name} | {acc} | {fric} | {pa} | {pf} | {pp} | {b} |")
    return "\n".join(lines)


def story_block(test_rows: list[dict[str, Any]], val_rows: list[dict[str, Any]] | None, names: list[str]) -> str:
    """The README's words about its headline table, from the rows: how its controllers were chosen, how many cases
    and rigs it rests on, which controllers are better than the paper on each suite, and which moved a payload."""

    def verdict(rows: list[dict[str, Any]]) -> tuple[list[str], dict[str, dict[str, Any]], int, int]:
        summary = compare.summarise(rows)
        paired = suites.paired_differences(rows, compare.PAIRED_REFERENCE)
        better = [n for n, d in paired.items() if suites.judge(rows, d, n, compare.PAIRED_REFERENCE).better]
        cases = len({(r["case"], r["plant"]) for r in rows})
        return better, summary, cases, len({r["plant"] for r in rows})

    better, summary, cases, rigs = verdict(test_rows)
    everyone = list(summary)
    shown = len(names)
    text = [
        f"The table rests on the test suite's {cases} cases on {rigs} rigs (the nominal one and {rigs - 1} held-out "
        "rigs); every interval is a 95% cluster bootstrap that resamples rigs. It shows "
        f"{shown} of the {len(everyone)} controllers compared, by one rule: passive, the paper's controller, the best "
        "other classical controller, the best agent of each algorithm (best: the mean RMS acceleration error "
        "reduction on the validation suite), the recommended agent (`sac_recommended`: its training command and seed "
        "are in agents/pretrained/sac_recommended.json) and the two oracles; every controller is in "
        "[docs/results.md](docs/results.md).",
        "",
        "**Better than the paper** (the rig-level intervals of the paired change of the RMS acceleration error and of "
        "the static friction below zero, the peak position error's not above zero, no jolt or motion at rest on any "
        "rig where the paper's controller holds the payload still, on every other rig no more jolt cases than the "
        "paper's, and no case ended early, by a slack cable or an end stop, where the paper's controller runs to the "
        "end), on the test suite: " + (", ".join(better) if better else "no controller") + ".",
    ]
    if val_rows is not None:
        val_better = verdict(val_rows)[0]
        text[-1] += " On the validation suite: " + (", ".join(val_better) if val_better else "no controller") + "."
    def count(k: int, what: str) -> str:
        return f"{k} {what}" + ("" if k == 1 else "s")

    moving = [f"{n} ({count(summary[n]['jolts'][0], 'case')} on {count(len(summary[n]['jolt_rigs']), 'rig')})"
              for n in everyone if summary[n]["jolts"][0]]  # fmt: skip
    text += ["", "Moved a payload by itself (a jolt before or against the force, or motion at rest) on the test suite: "
             + (", ".join(moving) if moving else "none") + "."]  # fmt: skip
    return "\n".join(text)


#: the last row of the step tests' hierarchy
OPTIMUM = "each rig's best command sequence after the step"


def step_levels(
    rows: list[dict[str, Any]], bound_rows: list[dict[str, Any]], names: list[str]
) -> list[tuple[str, str, stats.Stat]]:
    """On the step tests: ``(name, what it is, mean reduction)`` of ``names`` (the RMS acceleration error reduction
    against passive, from the comparison's rows), then of each rig's best command sequence after the step
    (``experiments.bound``'s rows, on the frictionless rig: the same yardstick, the bound no controller beats), each
    over the same cases."""
    steps = [r for r in rows if r["group"] == "step"]
    kinds = {r["controller"]: r["kind"] for r in steps}
    cases = {(r["case"], r["plant"]) for r in steps}
    out = [(n, kinds[n], stats.mean_ci([r["acc_reduction"] for r in steps if r["controller"] == n])) for n in names]
    optimum = [1.0 - float(b["bound"]) / float(b["passive"]) for b in bound_rows if (b["case"], b["plant"]) in cases]
    if len(optimum) != len(cases):
        raise ValueError(f"the bound covers {len(optimum)} of the comparison's {len(cases)} step cases: run "
                         "python -m experiments.bound on the same suite")  # fmt: skip
    return [*out, (OPTIMUM, "bound: knows the rig and the step (frictionless rig, `experiments.bound`)", stats.mean_ci(optimum))]


def step_hierarchy(levels: list[tuple[str, str, stats.Stat]]) -> str:
    """Markdown of :func:`step_levels`."""
    lines = ["| controller | what it is | RMS acc. error reduction vs passive, step tests |", "|---|---|---|"]
    lines += [f"| {n} | {k} | {st.format(100, 1, '%')} |" for n, k, st in levels]
    return "\n".join(lines)


def plot_step_levels(levels: list[tuple[str, str, stats.Stat]], path: Path) -> Path:
    """Horizontal bars of :func:`step_levels` with their intervals: controllers solid, bounds hatched."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(9, 0.42 * len(levels) + 1.4))
    for i, (name, kind, st) in enumerate(levels):
        bound = "bound" in kind or kind.startswith("oracle")
        err = None if not st.has_interval else [[100 * (st.mean - st.lo)], [100 * (st.hi - st.mean)]]
        color = "0.3" if name == labels.PASSIVE else "0.7" if bound else "tab:green" if "agent" in kind else "tab:blue"
        ax.barh(i, 100 * st.mean, xerr=err, capsize=3, color=color, hatch="//" if bound else None, edgecolor="0.2")
        ax.text(1, i, f"{100 * st.mean:.1f}% (n={st.n})", va="center", fontsize=7,
                bbox={"facecolor": "w", "edgecolor": "none", "pad": 1})  # fmt: skip
    ticks = ["per-rig optimum" if n == OPTIMUM else n for n, _, _ in levels]
    kinds = ["bound" if ("bound" in k or k.startswith("oracle")) else k for _, k, _ in levels]
    ax.set_yticks(range(len(levels)), [f"{n}\n({k})" for n, k in zip(ticks, kinds, strict=True)], fontsize=7)
    ax.invert_yaxis()
    ax.set_xlim(0, 100)
    ax.set_xlabel("RMS acceleration error reduction vs passive on the step tests (%), mean [95% interval]")
    ax.set_title("Step tests of the test suite: controllers, then the bounds that know the true state", fontsize=9)
    ax.grid(axis="x", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def replace_block(text: str, name: str, body: str, tag: str = "results") -> str:
    """Replace what lies between ``<!-- TAG:NAME -->`` and ``<!-- /TAG:NAME -->`` (each on a line of its own) with
    ``body``: every generated block of the README and ``docs/`` is filled by this."""
    start, end = f"<!-- {tag}:{name} -->", f"<!-- /{tag}:{name} -->"
    pattern = re.compile(rf"({re.escape(start)}\n)(?:.*?\n)?({re.escape(end)})", re.S)
    if not pattern.search(text):
        raise ValueError(f"no {start} ... {end} block to fill")
    return pattern.sub(lambda m: m.group(1) + body + "\n" + m.group(2), text)


#: the pages' blocks a command's output file fills: flag -> (page, file in the flag's DIR, the table rows only?, the
#: command that writes the file)
PAGE_BLOCKS = {
    "faults": ("safety.md", "summary.md", True, "python -m experiments.faults --episodes 10"),
    "damping": ("controllers.md", "table.md", False, "python -m experiments.damping --suite test --estimator"),
    "saturation": ("controllers.md", "table.md", False, "python -m experiments.saturation"),
    "margins": ("controllers.md", "margins.md", False, "python -m experiments.margins"),
    "tradeoff": ("controllers.md", "tradeoff_validation.md", False, "python -m experiments.tradeoff --suite validation"),
}


def fill_page_block(docs: Path, name: str, folder: Path) -> Path:
    """Fill the block ``name`` of its page (:data:`PAGE_BLOCKS`) from the file its command wrote into ``folder``."""
    page_name, file, rows_only, command = PAGE_BLOCKS[name]
    source = folder / file
    if not source.is_file():
        raise FileNotFoundError(f"no {source}: run {command} first")
    body = source.read_text().strip()
    if rows_only:
        body = "\n".join(line for line in body.splitlines() if line.startswith("|"))
    page = docs / page_name
    page.write_text(replace_block(page.read_text(), name, body))
    for png in folder.glob("*.png") if name == "margins" else ():
        (docs / "images").mkdir(parents=True, exist_ok=True)
        shutil.copy2(png, docs / "images" / png.name)
    return page


def axis_block(folder: Path) -> str:
    """Every controller's passing values per axis from the ``scores.csv`` that ``python -m experiments.robustness``
    wrote into ``folder`` (and the command, from its ``run.csv``)."""
    rows = _read_csv(folder / "scores.csv")
    run = _read_csv(folder / "run.csv")[0] if (folder / "run.csv").is_file() else {}
    axes = list(dict.fromkeys(r["axis"] for r in rows))
    lines = [
        f"Written by `{run.get('command', 'python -m experiments.robustness')}`: passing values of each axis (the "
        "robustness score's rule), and the values that fail.",
        "",
        "| controller | " + " | ".join(axes) + " |",
        "|---" * (len(axes) + 1) + "|",
    ]
    by = {(r["controller"], r["axis"]): r for r in rows}
    for name in dict.fromkeys(r["controller"] for r in rows):
        cells = []
        for a in axes:
            r = by.get((name, a))
            failing = f" (fails {r['failing_values']})" if r and r["failing_values"] else ""
            cells.append(f"{r['passing']}/{r['values']}{failing}" if r else "-")
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def joint_block(folder: Path) -> str:
    """The joint-departure table from what ``python -m experiments.robustness --joint N`` wrote into ``folder``."""
    rows = _read_csv(folder / "joint.csv")
    run = _read_csv(folder / "joint_run.csv")[0] if (folder / "joint_run.csv").is_file() else {}

    def pct(r: dict[str, str], key: str, lo: str, hi: str) -> str:
        mean = f"{100 * float(r[key]):.1f}%"
        return mean + (f" [{100 * float(r[lo]):.1f}, {100 * float(r[hi]):.1f}]" if r[lo] not in ("", "nan") else "")

    lines = [
        f"Written by `{run.get('command', 'python -m experiments.robustness --joint N')}` ({run.get('suite', '?')} draw, "
        f"{run.get('rigs', '?')} rigs, {run.get('ranges', '?')} ranges, {run.get('cases_per_controller', '?')} cases per "
        f"controller, {run.get('wall_time_s', '?')} s). Each rig of the training randomisation departs on every axis at "
        "once, each value drawn from its axis's joint range (the table below); the cases are a sweep point's. Mean "
        "[95% interval over rigs].",
        "",
        "| controller | failures | jolts | rest motion | RMS acc. error reduction vs passive | step tests' reduction | "
        "static friction reduction | peak pos. error (mm) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(f"| {r['controller']} | {r['failures']} of {r['cases']} | {r['jolts']} | {r['rest_motion']} | "
                     f"{pct(r, 'acc_reduction', 'acc_lo', 'acc_hi')} | {pct(r, 'step_reduction', 'step_lo', 'step_hi')} | "
                     f"{pct(r, 'friction_reduction', 'friction_lo', 'friction_hi')} | "
                     f"{1e3 * float(r['peak_pos_error']):.1f} |")  # fmt: skip
    from gc_env.protocol import robustness as rb

    wide = run.get("ranges") == "wide"
    lines += ["", "| axis | joint range |", "|---|---|"]
    lines += [f"| {a.name} | {a.joint_range(wide)[0]:g} to {a.joint_range(wide)[1]:g} |" for a in rb.AXES]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m experiments.docs", description=__doc__.split("\n")[0])
    parser.add_argument("--results", type=Path, default=Path("results/compare"), help="where compare wrote (default %(default)s)")
    parser.add_argument("--readme", type=Path, default=Path("README.md"), help="the README to update (default %(default)s)")
    parser.add_argument("--docs-dir", dest="docs", type=Path, default=Path("docs"), help="the docs folder (default %(default)s)")
    parser.add_argument(
        "--study", nargs="+", default=[], metavar="NAME",
        help="also these studies: each one's report on its report suite into docs/studies/NAME/, and the blocks "
        "study-NAME and study-time-NAME of the README and docs pages (default: none)",
    )  # fmt: skip
    parser.add_argument("--storage", dest="study_storage", default=None, help="the study's storage URL (default sqlite:///runs/studies.db)")
    parser.add_argument(
        "--training", nargs="+", default=[], metavar="[BLOCK=]DIR",
        help="also seeds tables of experiments.train_bench --recommended-seeds ... --out DIR: DIR/seeds.md into "
        "docs/training.md's block training-BLOCK (DIR alone: training-seeds, the recommended configuration's) "
        "(default: leave it)",
    )  # fmt: skip
    parser.add_argument(
        "--bound", type=Path, default=None, metavar="DIR",
        help="where python -m experiments.bound wrote bound.csv: results.md then shows the step tests' hierarchy up to "
        "each rig's best command sequence (default: bound/ beside --results' folder, results/bound; left out if it "
        "has none)",
    )
    parser.add_argument(
        "--install", type=Path, default=None, metavar="DIR",
        help="also what each extra's install adds (python -m experiments.bench --install-extra EXTRA writes "
        "DIR/install-EXTRA.md) into docs/training.md's blocks install-EXTRA (default: leave them)",
    )
    for name, (page, file, _, command) in PAGE_BLOCKS.items():
        parser.add_argument(
            f"--{name}", type=Path, default=None, metavar="DIR",
            help=f"also the {name} block of docs/{page} from DIR/{file} ({command} writes it; default: leave it)",
        )  # fmt: skip
    parser.add_argument(
        "--robustness", type=Path, default=None, metavar="DIR",
        help="also docs/robustness.md and the README's robustness block from what python -m experiments.robustness "
        "wrote into DIR (default: results/robustness if it has scores.csv)",
    )  # fmt: skip
    parser.add_argument(
        "--timing", type=Path, default=Path("results/compare_bench"), metavar="DIR",
        help="python -m experiments.compare_bench's timing.md, for docs/results.md (default %(default)s; left out if absent)",
    )  # fmt: skip
    for block, (file, _, command, _) in ROBUSTNESS_BLOCKS.items():
        parser.add_argument(
            f"--{block}", type=Path, default=None, metavar="DIR",
            help=f"also the block {block} of docs/robustness.md from DIR/{file} ({command}; default: leave it)",
        )  # fmt: skip
    args = parser.parse_args(argv)
    robustness_dir = args.robustness or Path("results/robustness")
    if (robustness_dir / "scores.csv").is_file():  # the whole page first: the blocks below go into it
        robustness_page(robustness_dir, args.docs, args.readme, args.timing)
    elif args.robustness is not None:
        raise FileNotFoundError(f"no {robustness_dir / 'scores.csv'}: run python -m experiments.robustness first")
    for block, (file, heading, _, body) in ROBUSTNESS_BLOCKS.items():
        folder = getattr(args, block.replace("-", "_"))
        if folder is None:
            continue
        if not (folder / file).is_file():
            raise FileNotFoundError(f"no {folder / file}: run python -m experiments.robustness first (see --help)")
        page = args.docs / "robustness.md"
        text = page.read_text()
        if f"<!-- results:{block} -->" not in text:
            text = text.rstrip("\n") + f"\n\n{heading}\n\n<!-- results:{block} -->\n<!-- /results:{block} -->\n"
        page.write_text(replace_block(text, block, body(folder)))
    for name in PAGE_BLOCKS:
        if getattr(args, name) is not None:
            fill_page_block(args.docs, name, getattr(args, name))
    if args.training:
        page = args.docs / "training.md"
        text = page.read_text()
        for item in args.training:
            block, _, folder = item.rpartition("=")
            # seeds of the recommended configuration (seeds.md), or the race to the first win (train_bench.md)
            found = [Path(folder) / n for n in ("seeds.md", "train_bench.md", "fresh_draws.md") if (Path(folder) / n).is_file()]
            if not found:
                raise FileNotFoundError(
                    f"no seeds.md or train_bench.md in {folder}: run python -m experiments.train_bench "
                    f"--recommended-seeds 0 1 2 3 4 (or --seeds 0) --out {folder} first"
                )
            text = replace_block(text, f"training-{block or 'seeds'}", found[0].read_text().strip())
        page.write_text(text)
    if args.install is not None:
        notes = sorted(args.install.glob("install-*.md"))
        if not notes:
            raise FileNotFoundError(f"no install-*.md in {args.install}: run python -m experiments.bench --install-extra jax")
        page = args.docs / "training.md"
        text = page.read_text()
        for note in notes:
            text = replace_block(text, note.stem, note.read_text().strip())
        page.write_text(text)
    if not (args.results / "test" / "results.csv").is_file() and (
        args.training or args.install or any(getattr(args, n) is not None for n in PAGE_BLOCKS)
        or any(getattr(args, b.replace("-", "_")) is not None for b in ROBUSTNESS_BLOCKS)
    ):
        print(f"wrote the pages asked for; no {args.results / 'test' / 'results.csv'}, so the README and results.md "
              "are left as they are (python -m experiments.compare writes it)")  # fmt: skip
        return 0
    test_rows = read_rows(args.results / "test" / "results.csv")
    summary_md = (args.results / "test" / "summary.md").read_text()
    images = args.docs / "images" / "results"
    images.mkdir(parents=True, exist_ok=True)
    for png in (args.results / "test").glob("*.png"):
        shutil.copy2(png, images / png.name)
    summary_md = re.sub(r"!\[([^\]]*)\]\(([^)/]+\.png)\)", r"![\1](images/results/\2)", summary_md)
    parts = [
        "<!-- generated by python -m experiments.docs from results/compare/: do not edit by hand -->",
        "",
        summary_md.replace(
            "# Controller comparison on the test suite", "# Results: the controller comparison on the test suite", 1
        ),
    ]
    val = args.results / "validation" / "results.csv"
    val_rows = read_rows(val) if val.is_file() else None
    names = story_names(test_rows, val_rows)  # chosen on validation; loads every shipped agent's metadata: once
    bound_csv = (args.bound or args.results.parent / "bound") / "bound.csv"
    if bound_csv.is_file():
        with open(bound_csv, newline="") as fh:
            levels = step_levels(test_rows, list(csv.DictReader(fh)), names)
        parts += [
            "",
            "## The hierarchy on the step tests, up to each rig's best command sequence",
            "",
            "Mean over the step tests of the test suite (each case's reduction against passive). Controllers anyone "
            "could run, then the bounds: the oracles know the true force, friction and state; each rig's best "
            "command sequence after the step (`python -m experiments.bound`: least squares on the commands, on the "
            "rig without friction) is what no controller, with any sensors, beats.",
            "",
            step_hierarchy(levels),
            "",
            "![the step tests' hierarchy](images/results/step_hierarchy.png)",
        ]
        plot_step_levels(levels, images / "step_hierarchy.png")
    else:
        print(f"no {bound_csv}: results.md leaves out the step tests' bound (python -m experiments.bound writes it)")
    timing = args.timing / "timing.md"
    if timing.is_file():
        parts += ["", "## How long the main job takes", "", timing.read_text().strip()]
    if val_rows is not None:
        parts += ["", "## The validation suite (where every choice was made)", "", headline_table(val_rows)]
    front = figures.plot_paired(test_rows, names, images / "paired.png")
    heading, _, body = parts[2].partition("\n")  # the figure right under the page's title
    parts[2] = f"{heading}\n\n![{FRONT_ALT}](images/results/paired.png)\n{body}"
    (args.docs / "results.md").write_text("\n".join(parts) + "\n")
    readme = replace_block(args.readme.read_text(), "headline", headline_table(test_rows, names))
    if "<!-- results:costs -->" in readme and timing.is_file():  # what each command costs, as measured
        readme = replace_block(readme, "costs", timing.read_text().strip())
    if "<!-- results:figure -->" in readme:
        readme = replace_block(readme, "figure", f"![{FRONT_ALT}](docs/images/results/paired.png)")
    if "<!-- results:story -->" in readme:
        readme = replace_block(readme, "story", story_block(test_rows, val_rows, names))
    args.readme.write_text(readme)
    for name in args.study:
        pages = [args.readme, *sorted(args.docs.glob("*.md"))]
        changed = study_blocks(name, args.study_storage, args.docs / "studies" / name, pages)
        print(f"study {name}: wrote {args.docs / 'studies' / name}/; blocks changed in: {', '.join(map(str, changed)) or 'none'}")
    print(f"wrote {args.docs / 'results.md'}, {images}/ (the front page's figure: {front}) and the generated blocks "
          f"of {args.readme}")
    return 0


def _read_csv(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


#: the blocks of docs/robustness.md filled after its page is written, each from its own folder (``--<block> DIR``):
#: block -> (the file read in DIR, the section heading a page without the block gets, the command that writes DIR,
#: the block's body from DIR)
ROBUSTNESS_BLOCKS = {
    "joint": ("joint.csv", "## Joint departures: every axis at once (test draw)",
              "python -m experiments.robustness --joint N writes it", joint_block),
    "joint-validation": ("joint.csv", "## Joint departures: the validation draw",
                         "python -m experiments.robustness --joint N --suite validation", joint_block),
    "axis": ("scores.csv", "## One axis, more controllers",
             "every controller's passing values: a sweep of a few axes over other agents, e.g. python -m "
             "experiments.robustness --axes sensing_delay --agents-dir DIR", axis_block),
}  # fmt: skip


def robustness_page(folder: Path, docs: Path, readme: Path, timing_dir: Path) -> Path:
    """docs/robustness.md from ``folder`` (``python -m experiments.robustness`` wrote it): the definition, the score
    table (controllers x axes), each controller's least robust axes, where learned residuals and the paper's
    controller part ways, and the figures; and the README block ``robustness`` (the heatmap and the command)."""
    from gc_env.protocol import robustness as rb

    scores = _read_csv(folder / "scores.csv")
    run = _read_csv(folder / "run.csv")[0] if (folder / "run.csv").is_file() else {}
    if run.get("quick") == "1":
        raise ValueError(f"{folder} holds a quick smoke run's scores (two rigs, three values an axis): they are not the "
                         "sweep's; run python -m experiments.robustness without --quick for the docs")  # fmt: skip
    images = docs / "images" / "robustness"
    images.mkdir(parents=True, exist_ok=True)
    for png in folder.glob("*.png"):
        shutil.copy2(png, images / png.name)
    names = list(dict.fromkeys(s["controller"] for s in scores))
    axes = list(dict.fromkeys(s["axis"] for s in scores))
    cell = {(s["controller"], s["axis"]): s for s in scores}
    table = ["| controller | " + " | ".join(axes) + " | mean |", "|---|" + "---|" * (len(axes) + 1)]
    for n in names:
        vals = [float(cell[(n, a)]["score"]) for a in axes]
        table.append(f"| {n} | " + " | ".join(f"{cell[(n, a)]['passing']}/{cell[(n, a)]['values']}" for a in axes)
                     + f" | {sum(vals) / len(vals):.2f} |")  # fmt: skip
    least = ["| controller | least robust axes (passing values / values; the values that fail) |", "|---|---|"]
    for n in names:
        low = sorted((cell[(n, a)] for a in axes), key=lambda s: float(s["score"]))[:3]
        text = "; ".join(f"{s['axis']} {s['passing']}/{s['values']} (fails at {s['failing_values']})" for s in low
                         if float(s["score"]) < 1) or "none: every value of every axis passes"  # fmt: skip
        least.append(f"| {n} | {text} |")
    paper = labels.PAPER
    residuals = [n for n in names if cell[(n, axes[0])]["kind"] == "residual agent"]
    parting = ["| axis | the paper's controller | residual agents that fail where it passes | residual agents that "
               "pass where it fails |", "|---|---|---|---|"]  # fmt: skip
    if paper in names:
        for a in axes:
            mine = set(cell[(paper, a)]["failing_values"].split())
            worse, better = [], []
            for n in residuals:
                theirs = set(cell[(n, a)]["failing_values"].split())
                if theirs - mine:
                    worse.append(f"{n} ({' '.join(sorted(theirs - mine, key=float))})")
                if mine - theirs:
                    better.append(f"{n} ({' '.join(sorted(mine - theirs, key=float))})")
            p = cell[(paper, a)]
            parting.append(f"| {a} | {p['passing']}/{p['values']} | {', '.join(worse) or 'none'} | "
                           f"{', '.join(better) or 'none'} |")  # fmt: skip
    axis_rows = ["| axis | group | what the value is | how it changes the rig | values |", "|---|---|---|---|---|"]
    chosen = {a.name: a for a in rb.AXES}
    how = {"scale": "x the rig's own value", "offset": "+ the rig's own value", "set": "replaces the value"}
    for a in axes:
        ax = chosen[a]
        axis_rows.append(f"| {a} | {ax.group} | {ax.label} | {how[ax.kind]} | {', '.join(f'{v:g}' for v in ax.values)} |")
    timing = timing_dir / "timing.md"
    figures = sorted(p.name for p in folder.glob("robustness_*.png"))
    parts = [
        "<!-- generated by python -m experiments.docs from results/robustness/: do not edit by hand -->",
        "",
        "# Robustness: how each controller holds up as the rig departs from its model",
        "",
        f"Written by `{run.get('command', 'python -m experiments.robustness')}` ({run.get('axes', '?')} axes, "
        f"{run.get('points', '?')} points, {run.get('rigs_per_point', '?')} rigs a point, "
        f"{run.get('cases_per_controller', '?')} cases per controller, {run.get('controllers', '?')} controllers, "
        f"{run.get('wall_time_s', '?')} s on {run.get('jobs', '?')} worker(s)) and `python -m experiments.docs`.",
        "",
        "One axis at a time, every controller keeps its nominal design (built from the nominal `PlantParams`, as a "
        "rig owner tunes to the datasheet) and the rig's truth moves. Each point is measured on the same rigs drawn from "
        "the training randomisation (the sweep's own seeds), each with two steps (+1.03 N and -0.286 N), a slow force "
        "ramp (its sign alternating from rig to rig), a rest and random robot motion; at the nominal value a point is "
        "those rigs as they are (`tests/test_robustness.py` holds it to the suite's own rows). Failures count as the "
        "worst outcome, never as gaps: a case ended early (slack cable, end stop; a ramp only before the payload broke "
        f"free) or a diverging oscillation (the acceleration error's RMS growing more than {rb.DIVERGED_GROWTH:g}x "
        f"over half a second to at least {rb.DIVERGED_ACC:g} m/s^2, caught before it turns into NaN).",
        "",
        f"**Robustness score**: the share of an axis's values at which the controller has no failure, no jolt (a ramp "
        f"on which it moved the payload before or against the force) and no motion at rest, and keeps at least "
        f"{rb.KEEP_SHARE:.0%} of its own nominal RMS acceleration error reduction against passive.",
        "",
        "![robustness scores](images/robustness/scores.png)",
        "",
        "## The scores (passing values / values)",
        "",
        *table,
        "",
        "## Where each controller is least robust",
        "",
        *least,
        "",
        "## Where the learned residuals and the paper's controller part ways",
        "",
        "The values of each axis at which a residual agent fails and the paper's controller passes, and the reverse.",
        "",
        *parting,
        "",
        "## The axes",
        "",
        *axis_rows,
        "",
        "## Figures",
        "",
        "One panel per axis: the RMS acceleration error reduction against passive, a line per controller with its 95% "
        "interval over the rigs as a band, the nominal value dotted. Every number is in `robustness.csv` (axis x value x "
        "controller, with the friction reduction, peak velocity and position errors, motion at rest, jolts and "
        "failures), `scores.csv` and `cases.csv`.",
        "",
        *(f"![{f}](images/robustness/{f})" for f in figures),
    ]
    joint = folder / "joint.csv"
    parts += ["", "## Joint departures: every axis at once", "", "<!-- results:joint -->",
              *([joint_block(folder)] if joint.is_file() else []), "<!-- /results:joint -->"]  # fmt: skip
    if timing.is_file():
        parts += ["", "## How long the sweep takes", "", timing.read_text().strip()]
    page = docs / "robustness.md"
    page.write_text("\n".join(parts) + "\n")
    mean = {n: sum(float(cell[(n, a)]["score"]) for a in axes) / len(axes) for n in names}
    block = (
        "![robustness scores, controllers x axes](docs/images/robustness/scores.png)\n\n"
        f"Mean robustness score over {len(axes)} axes (`{run.get('command', 'python -m experiments.robustness')}`): "
        + ", ".join(f"{n} {mean[n]:.2f}" for n in sorted(names, key=lambda n: -mean[n]))
        + ". Per axis, the least robust axes and where the learned residuals break: [docs/robustness.md](docs/robustness.md)."
    )
    text = readme.read_text()
    if "<!-- results:robustness -->" in text:
        readme.write_text(replace_block(text, "robustness", block))
    return page


def study_blocks(name: str, storage_url: str | None, out: Path, pages: list[Path]) -> list[Path]:
    """The study's report on its report suite into ``out`` (``docs/studies/NAME``), then, in every page of ``pages``
    that has them, the blocks ``study-NAME`` (the aggregate table, which agent of each entry the choosing suite
    picked) and ``study-time-NAME`` (the status's projection of the whole study's wall time).  Returns the pages
    it changed; a study whose block no page has is an error."""
    from agents.study import default_storage_url, open_storage, open_study, pick, spec_of, status
    from agents.study_report import report

    url = storage_url or default_storage_url()
    study = open_study(name, open_storage(url))
    spec = spec_of(study)
    suite = spec.report_suite or spec.suite
    report(name, open_storage(url), out, suite=suite)
    # the report's tables, each after the first with the paragraph before it (what it shows)
    paragraphs = (out / "report.md").read_text().strip().split("\n\n")
    at = [i for i, p in enumerate(paragraphs) if p.startswith("|")]
    tables = [paragraphs[i] if k == 0 else f"{paragraphs[i - 1]}\n\n{paragraphs[i]}" for k, i in enumerate(at)]
    trials = study.get_trials(deepcopy=False)
    picked = []
    for e in spec.entries:
        t = pick(trials, e.name)
        if t is not None:
            picked.append(f"{e.name} seed {t.user_attrs['seed']} ({100 * t.value:.1f}% on {spec.suite})")
    intro = (
        f"Study `{name}` (`agents/studies/{name}.yml`), scored on the **{suite}** suite: {spec.timesteps} env steps per "
        f"trial, seeds {list(spec.seeds)}; runs x cases aggregated with rliable's estimators, 95% bootstrap "
        f"intervals resampling rigs and runs. The agent of each entry the {spec.suite} suite picked: "
        f"{'; '.join(picked) or 'none yet'}. "
        "Full report and figures: [{link}]({link})."
    )
    whole = next((line for line in status(name, url).splitlines() if line.startswith("the whole study")), "")
    changed, found = [], False
    for page in pages:
        link = Path(os.path.relpath(out / "report.md", page.parent)).as_posix()
        blocks = {
            f"study-{name}": intro.format(link=link) + "\n\n" + "\n\n".join(tables),
            f"study-time-{name}": whole or "(no trial has completed yet)",
        }
        text = page.read_text()
        new = text
        for block, body in blocks.items():
            if f"<!-- results:{block} -->" in new:
                new, found = replace_block(new, block, body), True
        if new != text:
            page.write_text(new)
            changed.append(page)
    if not found:
        raise ValueError(f"no page has a <!-- results:study-{name} --> block: add one where the study's table belongs")
    return changed


if __name__ == "__main__":
    from gc_env.cli import run_cli

    sys.exit(run_cli(main))
