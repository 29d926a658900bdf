"""Settings of every process (flag > ``TLGC_*`` env > TOML file > default).

Each setting is spelled once: a field of a :class:`ServiceSettings` subclass,
described in that class's numpydoc ``Attributes``. Its command-line flag is
derived from the field (:meth:`ServiceSettings.add_arguments`): ``--field-name``
unless a :class:`Flag` in the field's ``Annotated`` metadata says otherwise, the
help from the docstring, the environment variable and the default added; the
parsed flags become settings with :meth:`ServiceSettings.from_args`.
"""

from __future__ import annotations

import argparse
import faulthandler
import logging
import os
import re
import signal
import sys
import tomllib
import types
import typing
from dataclasses import dataclass
from pathlib import Path
from typing import (
    Annotated,
    Any,
    ClassVar,
    Final,
    Literal,
    TypeVar,
    get_args,
    get_origin,
)

import zenoh
from pydantic import Field
from pydantic.fields import FieldInfo
from pydantic_settings import (
    BaseSettings,
    InitSettingsSource,
    PydanticBaseSettingsSource,
    SettingsConfigDict,
)

from services.common.config import (
    DEFAULT_MAX_MESSAGE,
    DEFAULT_ROUTER,
    Endpoint,
    Security,
    loopback_config,
)

log = logging.getLogger("tlgc.zenoh")


def _env(name: str) -> str | None:
    wanted = name.lower()
    return next((v for k, v in os.environ.items() if k.lower() == wanted), None)


class _TomlSource(PydanticBaseSettingsSource):
    """The lowest-priority source: the TOML file of ``--config`` or ``TLGC_CONFIG``."""

    def __init__(self, settings_cls: type[BaseSettings], path: Path | None) -> None:
        super().__init__(settings_cls)
        self.path = path

    def get_field_value(
        self, field: FieldInfo, field_name: str
    ) -> tuple[Any, str, bool]:
        return None, field_name, False  # unused: __call__ reads the whole file

    def __call__(self) -> dict[str, Any]:
        if self.path is None:
            return {}
        try:
            with self.path.open("rb") as f:
                doc = tomllib.load(f)
        except (OSError, tomllib.TOMLDecodeError) as exc:
            raise ValueError(f"config file {self.path}: {exc}") from exc
        section: str = getattr(self.settings_cls, "section", "")
        values = {k: v for k, v in doc.items() if not isinstance(v, dict)}
        table = doc.get(section, {}) if section else {}
        values.update(table if isinstance(table, dict) else {})
        unknown = sorted(set(values) - set(self.settings_cls.model_fields))
        if unknown:
            raise ValueError(
                f"config file {self.path}: unknown setting(s) {unknown} for "
                f"{section or 'this command'}; "
                f"known: {sorted(self.settings_cls.model_fields)}"
            )
        return values


@dataclass(frozen=True)
class Flag:
    """How a setting appears on the command line, when not as ``--field-name``.

    Put it in the field's ``Annotated`` metadata.

    Attributes
    ----------
    name : str, optional
        The flag, e.g. ``"--connect"``; a name without dashes is a positional
        argument (optional: ``nargs="?"``).
    metavar : str, optional
    repeat : bool
        The flag may be given once per value (a list setting).
    aliases : tuple of str
        Other names of the flag.
    """

    name: str | None = None
    metavar: str | None = None
    repeat: bool = False
    aliases: tuple[str, ...] = ()


class ServiceSettings(BaseSettings):
    """Settings every process of the system shares.

    Attributes
    ----------
    config : Path, optional
        TOML file of settings (``TLGC_CONFIG``).
    router : str
        Endpoint of the router, ``tcp/HOST:PORT`` (``TLGC_ROUTER``): clients
        and services connect to it, the router listens on it.
    timeout_s : float
        How long a request waits for its reply, [s] (``TLGC_TIMEOUT_S``).
    lease_ms : int
        Zenoh session lease, [ms] (``TLGC_LEASE_MS``): a hung process is dropped
        by the router, and its liveliness token disappears, after about this.
    shared_memory : bool
        Zenoh's shared-memory transport between processes of one machine
        (``TLGC_SHARED_MEMORY``).
    log_level : str
        ``DEBUG``, ``INFO``, ``WARNING`` or ``ERROR`` (``TLGC_LOG_LEVEL``).
    max_message_bytes : int
        Largest zenoh message this process receives, [bytes]
        (``TLGC_MAX_MESSAGE_BYTES``): a larger one is dropped by the transport
        as it arrives, before it is held whole; default the largest request
        (64 MiB) and 1 MiB for its key and encoding.
    tls_root_ca : Path, optional
        CA certificate (PEM) that verifies the router of a ``tls/`` endpoint
        (``TLGC_TLS_ROOT_CA``).
    tls_cert : Path, optional
        Certificate (PEM) of this process (``TLGC_TLS_CERT``): the router's,
        presented on its ``tls/`` endpoint.
    tls_key : Path, optional
        Private key (PEM) of ``tls_cert`` (``TLGC_TLS_KEY``).
    username : str, optional
        Zenoh user of this process (``TLGC_USERNAME``); the router's access
        control names what each user may do.
    password_file : Path, optional
        File holding the password of ``username`` on its first line
        (``TLGC_PASSWORD_FILE``).
    status_identity : bool
        Status replies carry the pid, the host and file paths
        (``TLGC_STATUS_IDENTITY``); off, they carry neither.
    """

    model_config = SettingsConfigDict(env_prefix="TLGC_", extra="forbid", frozen=True)
    section: ClassVar[str] = ""

    config: Path | None = None
    router: Annotated[Endpoint, Flag("--connect", metavar="tcp/HOST:PORT")] = (
        DEFAULT_ROUTER
    )
    timeout_s: Annotated[float, Field(gt=0), Flag("--timeout")] = 10.0
    lease_ms: Annotated[int, Field(ge=500)] = 5000
    shared_memory: bool = True
    log_level: Literal["DEBUG", "INFO", "WARNING", "ERROR"] = "INFO"
    max_message_bytes: Annotated[int, Field(ge=64 * 1024)] = DEFAULT_MAX_MESSAGE
    tls_root_ca: Path | None = None
    tls_cert: Path | None = None
    tls_key: Path | None = None
    username: str | None = None
    password_file: Path | None = None
    status_identity: bool = False

    @classmethod
    def settings_customise_sources(
        cls,
        settings_cls: type[BaseSettings],
        init_settings: PydanticBaseSettingsSource,
        env_settings: PydanticBaseSettingsSource,
        dotenv_settings: PydanticBaseSettingsSource,
        file_secret_settings: PydanticBaseSettingsSource,
    ) -> tuple[PydanticBaseSettingsSource, ...]:
        """Order the sources: flags (init kwargs), environment, TOML file."""
        flags = (
            init_settings.init_kwargs
            if isinstance(init_settings, InitSettingsSource)
            else {}
        )
        path = flags.get("config") or _env("TLGC_CONFIG")
        return (
            init_settings,
            env_settings,
            _TomlSource(settings_cls, Path(path) if path else None),
        )

    @classmethod
    def add_arguments(
        cls, parser: argparse.ArgumentParser, *, exclude: tuple[str, ...] = ()
    ) -> None:
        """Add a flag for every setting of this class (but ``exclude``) to ``parser``.

        Parameters
        ----------
        parser : argparse.ArgumentParser
        exclude : tuple of str
            Fields that get no flag (the router has ``--listen``, not
            ``--connect``).
        """
        docs = _attribute_docs(cls)
        for name, field in cls.model_fields.items():
            if name not in exclude:
                _add_flag(parser, cls, name, field, docs.get(name, ""))

    @classmethod
    def from_args(cls: type[S], args: argparse.Namespace, **given: Any) -> S:
        """Return the settings, with the flags that were given (not None) on top.

        Parameters
        ----------
        args : argparse.Namespace
            Parsed by a parser that :meth:`add_arguments` filled.
        **given
            Settings the caller fixes (they win over the flags).
        """
        flags = {n: getattr(args, n, None) for n in cls.model_fields}
        return cls.from_flags(**flags, **given)

    @classmethod
    def from_flags(cls: type[S], **flags: Any) -> S:
        """Return the settings, with the flags that were given (not None) on top."""
        return cls(**{k: v for k, v in flags.items() if v is not None})

    def client_config(self, *, wait_for_router: bool) -> zenoh.Config:
        """Return the zenoh config of a client of :attr:`router`.

        Parameters
        ----------
        wait_for_router : bool
            True for services: wait for the router for ever and reconnect to
            it. False for command-line clients: fail after :attr:`timeout_s`.
        """
        return loopback_config(
            "client",
            connect=[self.router],
            connect_timeout_ms=-1 if wait_for_router else int(self.timeout_s * 1000),
            lease_ms=self.lease_ms,
            shared_memory=self.shared_memory,
            max_message_bytes=self.max_message_bytes,
            security=self.security(),
        )

    def security(self) -> Security | None:
        """Return the TLS files and credentials of these settings, or None.

        Raises
        ------
        ValueError
            If ``username`` is set without a readable ``password_file``.
        """
        password = None
        if self.username is not None:
            if self.password_file is None:
                raise ValueError("username is set but password_file is not")
            try:
                password = self.password_file.read_text().splitlines()[0]
            except (OSError, IndexError) as exc:
                raise ValueError(f"password_file {self.password_file}: {exc}") from exc
        found = Security(
            self.tls_root_ca, self.tls_cert, self.tls_key, self.username, password
        )
        return None if found == Security() else found


S = TypeVar("S", bound=ServiceSettings)


def _attribute_docs(cls: type) -> dict[str, str]:
    """Return each attribute's description from the numpydoc ``Attributes``.

    The classes of the MRO are read base first, so a subclass's text wins. The
    ``(``TLGC_X``)`` notes are dropped: the flag's help adds the variable.
    """
    docs: dict[str, str] = {}
    for klass in reversed(cls.__mro__):
        text = (klass.__dict__.get("__doc__") or "").split("Attributes\n", 1)
        if len(text) < 2:
            continue
        name = None
        for line in text[1].splitlines()[1:]:
            head = re.match(r"^    (\w+) : ", line)
            if head:
                name = head.group(1)
                docs[name] = ""
            elif name and line.startswith("        "):
                docs[name] = f"{docs[name]} {line.strip()}".strip()
            elif line.strip() and not line.startswith(" "):
                break
    plain = {}
    for k, v in docs.items():
        v = re.sub(r"\s*\(``TLGC_\w+``[^)]*\)", "", v).strip(" ;,")
        v = re.sub(r":\w+:`~?([^`]+)`", r"\1", v)
        plain[k] = re.sub(r"``([^`]+)``", r"\1", v).replace("%", "%%")
    return plain


def _plain_type(annotation: Any) -> Any:
    """Return the type under ``Annotated`` and ``X | None``."""
    while get_origin(annotation) is Annotated:
        annotation = get_args(annotation)[0]
    if get_origin(annotation) in (typing.Union, types.UnionType):
        rest = [a for a in get_args(annotation) if a is not type(None)]
        return _plain_type(rest[0]) if len(rest) == 1 else str
    return annotation


def _add_flag(
    parser: argparse.ArgumentParser,
    cls: type[BaseSettings],
    name: str,
    field: FieldInfo,
    doc: str,
) -> None:
    flag = next((m for m in field.metadata if isinstance(m, Flag)), Flag())
    kind = _plain_type(field.annotation)
    default = field.get_default(call_default_factory=True)
    env = f"{cls.model_config.get('env_prefix', '')}{name}".upper()
    shown = "" if default in (None, [], "") else f"; default {default}"
    options: dict[str, Any] = {"help": f"{doc} (env {env}{shown})"}
    if flag.metavar:
        options["metavar"] = flag.metavar
    if kind is bool:
        options["action"] = argparse.BooleanOptionalAction
    elif get_origin(kind) is Literal:
        options["choices"] = list(get_args(kind))
    elif get_origin(kind) is list:
        if flag.repeat:
            options["action"] = "append"
    elif kind in (int, float, Path):
        options["type"] = kind
    names = [flag.name or "--" + name.replace("_", "-"), *flag.aliases]
    if not names[0].startswith("-"):
        parser.add_argument(names[0], nargs="?", **options)
        return
    parser.add_argument(*names, dest=name, default=None, **options)


class ClientSettings(ServiceSettings):
    """Settings of the command-line clients (``[client]`` table).

    Attributes
    ----------
    learn_timeout_s : float
        How long ``tlgc learn`` waits for its reply, [s] (``TLGC_LEARN_TIMEOUT_S``).
    """

    section: ClassVar[str] = "client"

    learn_timeout_s: Annotated[float, Field(gt=0)] = 300.0


COMMON: Final = ("router", "config", "timeout_s", "log_level")
"""The settings every command takes as flags (:func:`add_common_arguments`)."""


def add_common_arguments(
    parser: argparse.ArgumentParser, *, connect: bool = True
) -> None:
    """Add the flags of :data:`COMMON` (without ``--connect`` if not ``connect``)."""
    exclude = tuple(n for n in ServiceSettings.model_fields if n not in COMMON)
    ServiceSettings.add_arguments(
        parser, exclude=exclude if connect else (*exclude, "router")
    )


def common_flags(args: argparse.Namespace) -> dict[str, Any]:
    """Return the settings of :data:`COMMON` that ``args`` holds."""
    return {n: getattr(args, n, None) for n in COMMON}


#: The signal on which a process that called :func:`configure_logging` writes
#: every thread's stack to stderr (:mod:`faulthandler`) and goes on; ``tlgc up``
#: sends it to a process that does not stop before it kills it.
STACKS_SIGNAL: Final = signal.SIGUSR1


def configure_logging(level: str = "INFO") -> None:
    """Log ``name: message`` lines with a time stamp to stderr.

    Also writes every thread's stack to stderr on :data:`STACKS_SIGNAL`.
    """
    logging.basicConfig(format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    logging.getLogger().setLevel(getattr(logging, level, logging.INFO))
    if sys.__stderr__ is not None:  # the process's own (not a test's capture)
        faulthandler.register(STACKS_SIGNAL, file=sys.__stderr__, all_threads=True)
