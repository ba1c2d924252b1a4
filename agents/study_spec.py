"""The spec of an agent study (``agents/studies/*.yml``): which entries (configurations) to train with which seeds,
for how many env steps, scored on which evaluation suite; an entry with a ``search:`` section is a hyperparameter
search whose values Optuna's sampler draws.  Everything is checked when the study is created: a malformed spec is a
``ValueError`` that names the key."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from agents.config import ALGOS, BASE_ENV_ID, KEEP, RESIDUAL_ENV_ID, load_hyperparams

__all__ = ["PRIMARY", "SUITES", "Entry", "Search", "StudySpec", "load_spec", "parse_spec"]

SUITES = ("validation", "test", "quick")
#: the objective each trial returns (maximised): the suite's mean RMS acceleration error reduction vs passive
PRIMARY = "acc_reduction"


@dataclass(frozen=True)
class Search:
    """A hyperparameter search of one entry: ``n_trials`` trials whose ``params`` Optuna's sampler draws.

    Each range is ``{low: L, high: H}`` (an integer range if both are integers; ``log: true`` for a log scale) or
    ``{choices: [...]}``."""

    n_trials: int
    params: dict[str, dict[str, Any]]

    def suggest(self, trial: Any, entry: str) -> dict[str, Any]:
        """The sampled hyperparameters (Optuna's parameter names carry the entry: ``<entry>.<name>``)."""
        out: dict[str, Any] = {}
        for key, rng in self.params.items():
            name = f"{entry}.{key}"
            if "choices" in rng:
                out[key] = trial.suggest_categorical(name, list(rng["choices"]))
            elif isinstance(rng["low"], int) and isinstance(rng["high"], int):
                out[key] = trial.suggest_int(name, rng["low"], rng["high"], log=bool(rng.get("log", False)))
            else:
                out[key] = trial.suggest_float(name, float(rng["low"]), float(rng["high"]), log=bool(rng.get("log", False)))
        return out


@dataclass(frozen=True)
class Entry:
    """One configuration of the study; ``None`` fields take ``agents.train.Args``'s defaults (an entry with only a
    name trains the recommended configuration)."""

    name: str
    algo: str | None = None
    lib: str | None = None
    env: str | None = None
    env_kwargs: dict[str, Any] | None = None
    hyperparams: dict[str, Any] = field(default_factory=dict)
    search: Search | None = None


@dataclass(frozen=True)
class StudySpec:
    """A study: every entry trained with every seed for ``timesteps`` env steps, evaluated on ``suite``."""

    seeds: tuple[int, ...]
    entries: tuple[Entry, ...]
    suite: str = "validation"
    timesteps: int | None = None
    """env steps per trial (None: each algorithm's n_timesteps)"""
    eval_freq: int = 5000
    """env steps between the learning curve's evaluations"""
    eval_episodes: int = 5
    report_suite: str | None = None
    """a second suite every trial is also scored on, for reporting only (``"test"``: the spec's ``suite`` chooses,
    this one reports; ``agents.study report --suite test``)"""
    keep: str | None = None
    """which model of each trial is its agent, for every entry alike (``agents.train --keep``: ``best-acc``,
    ``best`` or ``final``); None: the final model for an entry that names its ``algo``, the recommended
    configuration's own choice (``best-acc``) for an entry with only a name"""
    robustness: bool = False
    """also sweep every trial's agent over the robustness axes (``agents.scoring.agent_scores``, run by the
    workers like the training) on both draws of the sweep: the validation draw (user attribute
    ``robustness_validation``) for choosing, the test draw (``robustness``) for ``report``, which gives each entry's
    scores over its seeds"""
    joint: int = 0
    """> 0: also score every trial's agent on that many rigs of the joint-departure draw (test;
    ``agents.scoring.agent_joint``: every axis at once, beside the paper's controller on the same rigs)"""

    def slots(self) -> list[tuple[str, str, int]]:
        """``(slot, entry, seed)`` of every planned trial, seed-major (early results cover every entry)."""
        out = [(f"{e.name}/s{s}", e.name, s) for s in self.seeds for e in self.entries if e.search is None]
        for e in self.entries:
            if e.search is not None:
                out += [(f"{e.name}/t{k}", e.name, self.seeds[k % len(self.seeds)]) for k in range(e.search.n_trials)]
        return out

    def entry(self, name: str) -> Entry:
        return next(e for e in self.entries if e.name == name)

    def to_dict(self) -> dict[str, Any]:
        entries = []
        for e in self.entries:
            d: dict[str, Any] = {"name": e.name}
            optional = (("algo", e.algo), ("lib", e.lib), ("env", e.env), ("env_kwargs", e.env_kwargs))
            d.update({k: v for k, v in optional if v is not None})
            if e.hyperparams:
                d["hyperparams"] = e.hyperparams
            if e.search is not None:
                d["search"] = {"n_trials": e.search.n_trials, "params": e.search.params}
            entries.append(d)
        return {
            "timesteps": self.timesteps,
            "seeds": list(self.seeds),
            "suite": self.suite,
            "eval_freq": self.eval_freq,
            "eval_episodes": self.eval_episodes,
            "report_suite": self.report_suite,
            "keep": self.keep,
            "robustness": self.robustness,
            "joint": self.joint,
            "entries": entries,
        }


_SPEC_KEYS = {
    "timesteps", "seeds", "suite", "entries", "eval_freq", "eval_episodes", "report_suite", "keep", "robustness", "joint",
}  # fmt: skip
_ENTRY_KEYS = {"name", "algo", "lib", "env", "env_kwargs", "hyperparams", "search"}


def _int(value: Any, where: str, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise ValueError(f"{where} must be an integer >= {minimum}, got {value!r}")
    return value


def _mapping(value: Any, where: str) -> dict[str, Any]:
    if not isinstance(value, dict) or not all(isinstance(k, str) for k in value):
        raise ValueError(f"{where} must be a mapping with string keys, got {value!r}")
    return dict(value)


def _parse_search(data: Any, where: str) -> Search:
    data = _mapping(data, where)
    unknown = set(data) - {"n_trials", "params"}
    if unknown:
        raise ValueError(f"{where} has unknown keys {sorted(unknown)} (allowed: n_trials, params)")
    n_trials = _int(data.get("n_trials"), f"{where}.n_trials", 1)
    params = _mapping(data.get("params"), f"{where}.params")
    if not params:
        raise ValueError(f"{where}.params is empty")
    for key, rng in params.items():
        rng = _mapping(rng, f"{where}.params.{key}")
        if "choices" in rng:
            if set(rng) != {"choices"} or not isinstance(rng["choices"], list) or not rng["choices"]:
                raise ValueError(f"{where}.params.{key} must be {{choices: [a non-empty list]}}, got {rng!r}")
            continue
        if set(rng) - {"low", "high", "log"} or not {"low", "high"} <= set(rng):
            raise ValueError(f"{where}.params.{key} must be {{low: L, high: H[, log: true]}} or {{choices: [...]}}, got {rng!r}")
        low, high = rng["low"], rng["high"]
        if not all(isinstance(v, int | float) and not isinstance(v, bool) for v in (low, high)) or not low < high:
            raise ValueError(f"{where}.params.{key}: low and high must be numbers with low < high, got {rng!r}")
        if rng.get("log") and low <= 0:
            raise ValueError(f"{where}.params.{key}: a log range needs low > 0, got {low!r}")
        params[key] = rng
    return Search(n_trials, params)


def _parse_entry(data: Any, k: int) -> Entry:
    where = f"entries[{k}]"
    data = _mapping(data, where)
    unknown = set(data) - _ENTRY_KEYS
    if unknown:
        raise ValueError(f"{where} has unknown keys {sorted(unknown)} (allowed: {', '.join(sorted(_ENTRY_KEYS))})")
    name = data.get("name")
    if not isinstance(name, str) or not name or not all(c.isalnum() or c in "_-" for c in name):
        raise ValueError(f"{where}.name must be a plain word (letters, digits, _ and -), got {name!r}")
    algo = data.get("algo")
    if algo is not None and algo not in ALGOS:
        raise ValueError(f"{where} ({name}): algo {algo!r} is not one of {list(ALGOS)}")
    lib = data.get("lib")
    if lib is not None and lib not in ("sb3", "sbx"):
        raise ValueError(f"{where} ({name}): lib {lib!r} is not sb3 or sbx")
    env = data.get("env")
    if env is not None and env not in (RESIDUAL_ENV_ID, BASE_ENV_ID):
        raise ValueError(f"{where} ({name}): env {env!r} is not {RESIDUAL_ENV_ID} or {BASE_ENV_ID}")
    env_kwargs = None if data.get("env_kwargs") is None else _mapping(data["env_kwargs"], f"{where}.env_kwargs")
    hyperparams = _mapping(data.get("hyperparams") or {}, f"{where}.hyperparams")
    search = None if data.get("search") is None else _parse_search(data["search"], f"{where}.search")
    if algo is not None:  # the algorithm's hyperparameter file must exist and know the env
        load_hyperparams(algo, env or RESIDUAL_ENV_ID)
    return Entry(name, algo, lib, env, env_kwargs, hyperparams, search)


def parse_spec(data: Any) -> StudySpec:
    """A :class:`StudySpec` from the YAML's mapping; ``ValueError`` naming the key for anything malformed."""
    data = _mapping(data, "the spec")
    unknown = set(data) - _SPEC_KEYS
    if unknown:
        raise ValueError(f"the spec has unknown keys {sorted(unknown)} (allowed: {', '.join(sorted(_SPEC_KEYS))})")
    for key in ("seeds", "entries"):
        if key not in data:
            raise ValueError(f"the spec has no {key!r}")
    seeds = data["seeds"]
    if not isinstance(seeds, list) or not seeds:
        raise ValueError(f"seeds must be a non-empty list of integers, got {seeds!r}")
    seeds = tuple(_int(s, "every seed", 0) for s in seeds)
    if len(set(seeds)) != len(seeds):
        raise ValueError(f"seeds repeat: {list(seeds)}")
    entries = data["entries"]
    if not isinstance(entries, list) or not entries:
        raise ValueError("entries must be a non-empty list")
    parsed = tuple(_parse_entry(e, k) for k, e in enumerate(entries))
    names = [e.name for e in parsed]
    if len(set(names)) != len(names):
        raise ValueError(f"entry names repeat: {names}")
    suite = data.get("suite", "validation")
    if suite not in SUITES:
        raise ValueError(f"suite {suite!r} is not one of {list(SUITES)}")
    report_suite = data.get("report_suite")
    if report_suite is not None and (report_suite not in SUITES or report_suite == suite):
        raise ValueError(f"report_suite {report_suite!r} must be one of {list(SUITES)} other than suite {suite!r}")
    keep = data.get("keep")
    if keep is not None and keep not in KEEP:
        raise ValueError(f"keep {keep!r} is not one of {list(KEEP)}")
    robustness = data.get("robustness", False)
    if not isinstance(robustness, bool):
        raise ValueError(f"robustness {robustness!r} must be true or false")
    joint = data.get("joint", 0)
    if isinstance(joint, bool) or not isinstance(joint, int) or not 0 <= joint <= 500:
        raise ValueError(f"joint {joint!r} must be a number of rigs in [0, 500] (0: none)")
    timesteps = data.get("timesteps")
    if timesteps is not None:
        if isinstance(timesteps, float) and timesteps.is_integer():  # YAML's 3e4 is a float
            timesteps = int(timesteps)
        timesteps = _int(timesteps, "timesteps", 1)
    return StudySpec(
        seeds=seeds,
        entries=parsed,
        suite=suite,
        timesteps=timesteps,
        eval_freq=_int(data.get("eval_freq", 5000), "eval_freq", 1),
        eval_episodes=_int(data.get("eval_episodes", 5), "eval_episodes", 1),
        report_suite=report_suite,
        keep=keep,
        robustness=robustness,
        joint=joint,
    )


def load_spec(path: Path) -> StudySpec:
    """Read and check a study spec (YAML)."""
    import yaml  # [rl]: imported where used, so a missing extra is one line, not a failed import

    try:
        data = yaml.safe_load(Path(path).read_text())
    except yaml.YAMLError as exc:
        raise ValueError(f"{path} is not valid YAML: {exc}") from exc
    try:
        return parse_spec(data)
    except ValueError as exc:
        raise ValueError(f"{path}: {exc}") from exc
