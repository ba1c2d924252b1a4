"""The storage of agent studies (Optuna's RDB storage on SQLite or PostgreSQL) and the study in it: what
``agents.study`` (create, work, status, ship) and ``agents.study_report`` (report) both open, so neither imports
the other for it.

Storage URLs may carry a password (``postgresql://user:password@host/db``): every message, log line and file these
modules write shows a URL through :func:`display_url` (the password masked, an unparsable URL included) and every
database error through :func:`storage_errors` (its text scrubbed of the password as well).
"""

from __future__ import annotations

import re
import warnings
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from agents.study_spec import StudySpec, parse_spec

__all__ = [
    "MAX_RETRY",
    "check_url",
    "default_storage_url",
    "display_url",
    "open_storage",
    "open_study",
    "scrub",
    "spec_of",
    "storage_errors",
]

#: attempts of one (entry, seed) after the first, when its worker died or its training raised
MAX_RETRY = 3
#: what a masked password reads as
MASK = "***"
#: the URL forms a study storage takes, for the message about a URL that is not one
URL_FORMS = "sqlite:///path/to/studies.db or postgresql://user:password@host[:port]/database"


def default_storage_url() -> str:
    """``sqlite:///<current directory>/runs/studies.db``."""
    return f"sqlite:///{Path.cwd() / 'runs' / 'studies.db'}"


def _password(url: str) -> str | None:
    """The password of ``url`` as written, found without parsing the rest: what lies between the user's ``:`` and
    the last ``@`` before the host (``alice:S3CRETpw@host``, with or without a scheme; a port that is not a number
    does not matter)."""
    rest = url.split("://", 1)[1] if "://" in url else url
    at = rest.rfind("@")
    if at < 0:
        return None
    userinfo = rest[:at]
    if ":" not in userinfo:
        return None
    return userinfo.split(":", 1)[1] or None


def scrub(text: str, url: str) -> str:
    """``text`` with ``url``'s password (as written and percent-decoded) masked."""
    from urllib.parse import quote, unquote

    secret = _password(url)
    if not secret:
        return text
    for form in sorted({secret, unquote(secret), quote(unquote(secret), safe="")}, key=len, reverse=True):
        text = text.replace(form, MASK)
    return text


def display_url(url: str) -> str:
    """The URL with its password masked (for messages), parsable or not."""
    secret = _password(url)
    if not secret:
        return url
    rest = url.split("://", 1)[1] if "://" in url else url
    head = url[: len(url) - len(rest)]
    at = rest.rfind("@")
    user = rest[:at].split(":", 1)[0]
    return f"{head}{user}:{MASK}@{rest[at + 1 :]}"


def check_url(url: str) -> None:
    """``ValueError`` saying what is wrong with a URL that is not a database URL (never echoing its password):
    no scheme, a port that is not a number, no database."""
    shown = display_url(url)
    if "://" not in url:
        raise ValueError(f"storage {shown!r} is not a database URL: it has no scheme (give {URL_FORMS})")
    scheme, rest = url.split("://", 1)
    if not scheme or not re.fullmatch(r"[A-Za-z][A-Za-z0-9+._-]*", scheme):
        raise ValueError(f"storage {shown!r} is not a database URL: {scheme!r} is not a scheme (give {URL_FORMS})")
    if scheme.startswith("sqlite"):
        return
    after = rest[rest.rfind("@") + 1 :]  # the host, port, database and options (a password may hold a / or a :)
    hostport, _, database = after.partition("/")
    if ":" in hostport and not hostport.endswith("]"):
        port = hostport.rsplit(":", 1)[1]
        if not port.isdigit():
            raise ValueError(f"storage {shown!r}: the port {port!r} after the host is not a number ({URL_FORMS})")
    if not database.split("?", 1)[0]:
        raise ValueError(f"storage {shown!r} names no database after the host ({URL_FORMS})")


@contextmanager
def storage_errors(url: str) -> Iterator[None]:
    """Database errors (unreachable server, corrupt file, bad URL, missing driver) as one ``ValueError`` line, with
    the URL's password masked wherever the error's own text repeats it."""
    import sqlalchemy.exc

    try:
        yield
    except sqlalchemy.exc.SQLAlchemyError as exc:
        reason = getattr(exc, "orig", None) or exc
        text = scrub(f"{type(reason).__name__}: {reason}", url)
        raise ValueError(f"storage {display_url(url)}: {text}") from None
    except ImportError as exc:
        text = scrub(str(exc), url)
        raise ValueError(f"storage {display_url(url)} needs a database driver that is not installed: {text}") from None
    except ValueError as exc:  # SQLAlchemy's own URL parsing (a port that is not a number) raises a bare ValueError
        if _password(url) and _password(url) in str(exc):
            raise ValueError(scrub(str(exc), url)) from None
        raise


def _retry_callback() -> tuple[str, Any]:
    """Optuna's callback that queues a copy of a heartbeat-stale trial (renamed in Optuna 5)."""
    try:
        from optuna.storages import RetryHeartbeatStaleTrialCallback

        return "heartbeat_stale_trial_callback", RetryHeartbeatStaleTrialCallback(max_retry=MAX_RETRY)
    except ImportError:  # Optuna 4
        from optuna.storages import RetryFailedTrialCallback

        return "failed_trial_callback", RetryFailedTrialCallback(max_retry=MAX_RETRY)


def _with_driver(url: str) -> str:
    """A plain ``postgresql://`` URL with the PostgreSQL driver that is installed (SQLAlchemy's default is psycopg
    from 2.1 on, psycopg2 before)."""
    scheme, sep, rest = url.partition("://")
    if not sep or scheme not in ("postgresql", "postgres"):
        return url
    import importlib.util

    for module, dialect in (("psycopg", "postgresql+psycopg"), ("psycopg2", "postgresql+psycopg2")):
        if importlib.util.find_spec(module) is not None:
            return f"{dialect}://{rest}"
    return url


def _engine_kwargs(url: str) -> dict[str, Any]:
    engine_kwargs: dict[str, Any] = {"pool_pre_ping": True}
    if url.startswith("sqlite"):
        # wait for a writer instead of failing: several workers share the file (see docs/studies.md)
        engine_kwargs["connect_args"] = {"timeout": 60}
    elif url.startswith(("postgresql", "mysql")):
        engine_kwargs["connect_args"] = {"connect_timeout": 10}
    return engine_kwargs


def _sqlite_path(url: str) -> Path | None:
    """The file of a ``sqlite:///`` URL (None: in memory, or not SQLite)."""
    if not url.startswith("sqlite:///") or url == "sqlite:///:memory:":
        return None
    return Path(url.removeprefix("sqlite:///").split("?", 1)[0])


def _check_exists(url: str) -> None:
    """``ValueError`` unless ``url`` holds a study storage already (Optuna's tables), without creating anything: no
    file, no folder, no table."""
    import sqlalchemy

    path = _sqlite_path(url)
    if path is not None and not path.is_file():
        raise ValueError(f"no study storage at {path} (no such file); create a study first (python -m agents.study create)")
    engine = sqlalchemy.create_engine(_with_driver(url), **_engine_kwargs(url))
    try:
        if not sqlalchemy.inspect(engine).has_table("studies"):
            raise ValueError(f"{display_url(url)} holds no study storage; create a study first (python -m agents.study create)")
    finally:
        engine.dispose()


def open_storage(url: str | None = None, heartbeat: int | None = None, *, existing: bool = False) -> Any:
    """Optuna's ``RDBStorage`` on ``url`` (default: :func:`default_storage_url`); with ``heartbeat`` (s) the trials
    of this process send heartbeats and a trial silent for twice as long goes FAIL and is retried.  ``existing``:
    open a storage that is there already, and create nothing (no SQLite file or folder, no tables): what the
    commands that only read or work on a study use."""
    import optuna

    url = url or default_storage_url()
    check_url(url)
    kwargs: dict[str, Any] = {}
    if heartbeat is not None:
        if heartbeat < 1:
            raise ValueError(f"--heartbeat {heartbeat} must be at least 1 s")
        key, callback = _retry_callback()
        kwargs.update(heartbeat_interval=heartbeat, grace_period=2 * heartbeat, **{key: callback})
    with storage_errors(url), warnings.catch_warnings():
        if existing:
            _check_exists(url)
        else:
            path = _sqlite_path(url)
            if path is not None:
                path.parent.mkdir(parents=True, exist_ok=True)
        warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
        storage = optuna.storages.RDBStorage(_with_driver(url), engine_kwargs=_engine_kwargs(url), **kwargs)
    if url.startswith("sqlite"):
        _immediate_transactions(storage.engine)
    return storage


def _immediate_transactions(engine: Any) -> None:
    """Every SQLite transaction takes the write lock when it begins (``BEGIN IMMEDIATE``).  Optuna claims a WAITING
    trial by reading its state and then setting it RUNNING; it locks the row (``SELECT ... FOR UPDATE``), which SQLite
    ignores, and pysqlite begins the transaction only at the write: two workers could both read WAITING and both run
    the trial (seen about once in ten runs of two workers).  Serialised, the second one reads RUNNING and takes the
    next.  (SQLAlchemy's recipe for pysqlite transactions.)"""
    import sqlalchemy

    @sqlalchemy.event.listens_for(engine, "connect")
    def _no_implicit_begin(dbapi_connection: Any, record: Any) -> None:
        dbapi_connection.isolation_level = None  # pysqlite emits no BEGIN of its own

    @sqlalchemy.event.listens_for(engine, "begin")
    def _begin_immediate(connection: Any) -> None:
        connection.exec_driver_sql("BEGIN IMMEDIATE")

    engine.dispose()  # the connections Optuna opened while setting up had no such handlers


def open_study(name: str, storage: Any) -> Any:
    """The existing study ``name`` (``ValueError`` if the storage has none)."""
    import optuna

    try:
        return optuna.load_study(study_name=name, storage=storage)
    except KeyError:
        known = ", ".join(s.study_name for s in optuna.get_all_study_summaries(storage)) or "none"
        raise ValueError(f"no study {name!r} in {display_url(storage.url)} (studies there: {known}); create it first") from None


def spec_of(study: Any) -> StudySpec:
    """The spec the study was created with."""
    return parse_spec(study.user_attrs["spec"])
