"""Full ``ros2msg`` schema text of a ROS 2 message type, built from ``.msg`` files on disk.

The MCAP ``ros2`` profile stores, for each channel, the message's own ``.msg`` text followed by
the text of every message type it depends on (recursively), each introduced by a line of 80
``=`` and a ``MSG: pkg/Name`` line — the layout rosbag2's ``LocalMessageDefinitionSource``
writes and that ``mcap_ros2`` and ``rosbags`` parse.

Definitions are found as ``<prefix>/share/<pkg>/msg/<Name>.msg`` for each prefix of
``AMENT_PREFIX_PATH`` (a colcon ``install/`` or a Jazzy install), then in ``extra_dirs``
(a directory holding ``<pkg>/msg/<Name>.msg``, e.g. this repository's ``src/``), then in the
Python environment's own ``share/`` (the pip-installed ROS wheels put the standard messages there).
No ROS import: this runs in a notebook or a unit test as well as in the recorder node.
"""
from __future__ import annotations

import json
import os
import re
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable, Sequence

from cdpr_model.errors import CdprError

SEPARATOR = "=" * 80

#: Built-in field types of the ROS 2 ``.msg`` language (no dependency to resolve).
PRIMITIVE_TYPES = frozenset({
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16",
    "int32", "uint32", "int64", "uint64", "string", "wstring",
    # ROS 1 aliases still accepted by rosidl for old files
    "time", "duration",
})

_TYPE_RE = re.compile(r"^([A-Za-z][A-Za-z0-9_]*(?:/[A-Za-z][A-Za-z0-9_]*){0,2})")


class MessageDefinitionError(CdprError):
    """A message type is malformed or its ``.msg`` file cannot be found on the search path."""

    code = "MSGDEF_NOT_FOUND"


@dataclass(frozen=True)
class MessageDefinition:
    """The schema of one message type as an MCAP ``ros2msg`` schema needs it.

    Attributes:
        type_name: canonical ``pkg/msg/Name``.
        text: full schema text (own definition + dependencies with separators).
        dependencies: ``pkg/msg/Name`` of every nested message type, in the order written.
        type_hash: ``RIHS01_<sha256>`` from the ``.json`` type description next to the
            ``.msg`` file, or ``""`` when none was installed.
    """

    type_name: str
    text: str
    dependencies: tuple[str, ...]
    type_hash: str


def normalize_type_name(type_name: str, current_package: str | None = None) -> str:
    """``pkg/Name``, ``pkg/msg/Name`` or (inside ``current_package``) ``Name`` → ``pkg/msg/Name``."""
    if not isinstance(type_name, str) or not type_name:
        raise MessageDefinitionError(f"message type name must be a non-empty string, got {type_name!r}")
    parts = type_name.split("/")
    if len(parts) == 3:
        if parts[1] != "msg":
            raise MessageDefinitionError(
                f"{type_name!r} is not a message type (only 'msg' interfaces have ros2msg schemas)")
        pkg, name = parts[0], parts[2]
    elif len(parts) == 2:
        pkg, name = parts
    elif len(parts) == 1:
        if current_package is None:
            raise MessageDefinitionError(f"{type_name!r} has no package")
        # ROS 1 habit kept by rosidl: a bare Header means std_msgs/Header.
        pkg, name = ("std_msgs", "Header") if type_name == "Header" else (current_package, type_name)
    else:
        raise MessageDefinitionError(f"malformed message type name {type_name!r}")
    if not pkg or not name:
        raise MessageDefinitionError(f"malformed message type name {type_name!r}")
    return f"{pkg}/msg/{name}"


def default_search_prefixes() -> list[Path]:
    """Install prefixes searched for ``share/<pkg>/msg``: AMENT_PREFIX_PATH, then this Python's prefix."""
    prefixes = [Path(p) for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    for p in (sys.prefix, sys.base_prefix):
        if Path(p) not in prefixes:
            prefixes.append(Path(p))
    return prefixes


def _source_tree_dirs() -> list[Path]:
    """``<repo>/src`` of this checkout, so cdpr_interfaces resolves before it is built."""
    here = Path(__file__).resolve()
    for parent in here.parents:
        if (parent / "src" / "cdpr_interfaces" / "msg").is_dir():
            return [parent / "src"]
    return []


class MessageDefinitionSource:
    """Finds ``.msg`` files and builds full schemas, caching what it has read.

    Args:
        prefixes: install prefixes (``<prefix>/share/<pkg>/msg``); default
            :func:`default_search_prefixes`.
        extra_dirs: directories laid out ``<pkg>/msg/<Name>.msg`` searched after the prefixes;
            default: this repository's ``src/`` when running from a checkout.
    """

    def __init__(self, prefixes: Sequence[str | Path] | None = None,
                 extra_dirs: Sequence[str | Path] | None = None) -> None:
        self._prefixes = [Path(p) for p in (default_search_prefixes() if prefixes is None else prefixes)]
        self._extra = [Path(p) for p in (_source_tree_dirs() if extra_dirs is None else extra_dirs)]
        self._files: dict[str, Path] = {}
        self._cache: dict[str, MessageDefinition] = {}

    def _candidates(self, pkg: str, name: str) -> Iterable[Path]:
        for prefix in self._prefixes:
            yield prefix / "share" / pkg / "msg" / f"{name}.msg"
        for d in self._extra:
            yield d / pkg / "msg" / f"{name}.msg"

    def find_file(self, type_name: str) -> Path:
        """Path of the ``.msg`` file of ``type_name``; raises :class:`MessageDefinitionError`."""
        full = normalize_type_name(type_name)
        if full in self._files:
            return self._files[full]
        pkg, _, name = full.split("/")
        for cand in self._candidates(pkg, name):
            if cand.is_file():
                self._files[full] = cand
                return cand
        searched = [str(p) for p in self._prefixes] + [str(d) for d in self._extra]
        raise MessageDefinitionError(
            f"no definition of {full} (looked for share/{pkg}/msg/{name}.msg under {searched})")

    def own_text(self, type_name: str) -> str:
        """The type's own ``.msg`` text, unchanged except for a single trailing newline."""
        return self.find_file(type_name).read_text(encoding="utf-8").rstrip() + "\n"

    def type_hash(self, type_name: str) -> str:
        """``RIHS01_...`` hash of the type from its installed ``.json`` description, or ``""``."""
        full = normalize_type_name(type_name)
        json_path = self.find_file(full).with_suffix(".json")
        if not json_path.is_file():
            return ""
        try:
            doc = json.loads(json_path.read_text(encoding="utf-8"))
            for entry in doc.get("type_hashes", []):
                if entry.get("type_name") == full:
                    return str(entry.get("hash_string", ""))
        except (OSError, ValueError, AttributeError):
            return ""
        return ""

    def direct_dependencies(self, type_name: str) -> list[str]:
        """Nested message types used by the fields of ``type_name`` (``pkg/msg/Name``, first-use order)."""
        full = normalize_type_name(type_name)
        pkg = full.split("/")[0]
        deps: list[str] = []
        for line_no, raw in enumerate(self.own_text(full).splitlines(), start=1):
            line = raw.split("#", 1)[0].strip()
            if not line:
                continue
            match = _TYPE_RE.match(line)
            if match is None:
                raise MessageDefinitionError(
                    f"{self.find_file(full)}:{line_no}: cannot parse field line {raw!r}")
            base = match.group(1)
            if base in PRIMITIVE_TYPES:
                continue
            dep = normalize_type_name(base, current_package=pkg)
            if dep not in deps:
                deps.append(dep)
        return deps

    def definition(self, type_name: str) -> MessageDefinition:
        """Full ``ros2msg`` schema of ``type_name`` with all nested types, depth-first, each once."""
        full = normalize_type_name(type_name)
        cached = self._cache.get(full)
        if cached is not None:
            return cached
        order: list[str] = []
        stack: list[str] = []

        def visit(t: str) -> None:
            stack.append(t)
            for dep in self.direct_dependencies(t):
                if dep in stack:
                    raise MessageDefinitionError(
                        f"recursive message definition: {' -> '.join(stack + [dep])}")
                if dep not in order:
                    order.append(dep)
                    visit(dep)
            stack.pop()

        visit(full)
        parts = [self.own_text(full)]
        for dep in order:
            pkg, _, name = dep.split("/")
            parts.append(f"{SEPARATOR}\nMSG: {pkg}/{name}\n{self.own_text(dep)}")
        result = MessageDefinition(full, "".join(parts), tuple(order), self.type_hash(full))
        self._cache[full] = result
        return result


_DEFAULT_SOURCE: MessageDefinitionSource | None = None


def message_definition(type_name: str) -> MessageDefinition:
    """:meth:`MessageDefinitionSource.definition` with the default search path (cached)."""
    global _DEFAULT_SOURCE
    if _DEFAULT_SOURCE is None:
        _DEFAULT_SOURCE = MessageDefinitionSource()
    return _DEFAULT_SOURCE.definition(type_name)
