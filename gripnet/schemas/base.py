"""What every file schema shares: no unknown keys, exact scalar types, one error format.

A file model validates what its writer is about to write and what its readers read, so a
misspelt key or a number written as a string fails where it happens, naming the file and the
field. Files written before a format had ``schema_version`` read as version 1 (the field's
default); writers always set it.
"""

from __future__ import annotations

import math
import os
import re
from pathlib import Path
from typing import Annotated, Any, ClassVar, Generic, TypeVar

from pydantic import (
    AfterValidator,
    BaseModel,
    ConfigDict,
    Field,
    RootModel,
    StrictBool,
    StrictFloat,
    StrictInt,
    StrictStr,
    ValidationError,
)

from gripnet.atomic import read_json, read_json_object, write_json_atomic

# JSON scalars as gripnet writes them: a number is never a string or a bool, and an integer
# stays an integer (``int | float`` keeps ``100`` as ``100`` where ``float`` would write
# ``100.0``, so a file reads and writes back unchanged).
Str = StrictStr
Int = StrictInt
Bool = StrictBool
Num = StrictInt | StrictFloat


def _finite(value: float) -> float:
    if not math.isfinite(value):
        raise ValueError("must be a finite number")
    return value


def _non_negative(value: float) -> float:
    if value < 0:
        raise ValueError("must be a number >= 0")
    return value


def _positive(value: float) -> float:
    if not value > 0:
        raise ValueError("must be a positive number")
    return value


Finite = Annotated[Num, AfterValidator(_finite)]
NonNegative = Annotated[Finite, AfterValidator(_non_negative)]
Positive = Annotated[Finite, AfterValidator(_positive)]


def omitted(**kwargs: Any) -> Any:
    """A field that a file may leave out: absent from the dump unless given, and null only
    where its type allows null (unlike ``X | None = None``)."""
    return Field(None, **kwargs)


M = TypeVar("M", bound="FileModel")
P = TypeVar("P", bound="Part")
L = TypeVar("L", bound="ListFile[Any]")
RowT = TypeVar("RowT", bound="Part")


class Part(BaseModel):
    """A nested object of a file: unknown keys are refused like at the top level."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)

    @classmethod
    def parse(cls: type[P], data: Any, source: str, error: type[Exception]) -> P:
        """``data`` checked against this schema; a mismatch raises ``error`` naming ``source``
        and the field."""
        try:
            return cls.model_validate(data)
        except ValidationError as exc:
            raise error(f"{source}: {describe(exc)}") from None

    def dump(self) -> dict[str, Any]:
        """The JSON object: the keys that were given, in declaration order."""
        return self.model_dump(mode="json", exclude_unset=True, by_alias=True)


class FileModel(Part):
    """The top level of one JSON file. Subclasses declare ``schema_version`` (first version 1,
    the default, so files from before the field read) and list fields in the order their
    writer writes them: dumps follow the declaration order."""

    #: The file name a schema is documented under (``docs/schemas/NAME.schema.json``).
    schema_name: ClassVar[str] = ""

    @classmethod
    def read(cls: type[M], path: str | os.PathLike[str], error: type[Exception]) -> M:
        """The checked content of JSON file ``path`` (the caller checks that it exists)."""
        return cls.parse(read_json_object(path, error), str(path), error)

    @classmethod
    def build(cls: type[M], data: Any, source: str, error: type[Exception]) -> M:
        """What a writer writes: ``data`` at the current ``schema_version``, checked."""
        current = cls.model_fields["schema_version"].default
        return cls.parse({**data, "schema_version": current}, source, error)

    def write(
        self, path: str | os.PathLike[str], *, indent: int = 2, sort_keys: bool = False
    ) -> Path:
        """Write the file atomically (a reader sees the old file or the new one)."""
        return write_json_atomic(path, self.dump(), indent=indent, sort_keys=sort_keys)


class ListFile(RootModel[list[RowT]], Generic[RowT]):
    """A file that is a JSON list of rows (each row a :class:`Part`, so unknown keys are
    refused there).

    A list has nowhere to carry ``schema_version``, and readers and older sweeps rely on these
    files being bare lists, so they stay bare lists: a list file is version 1 of its rows' format
    by being a list, and a format that cannot read version 1 rows needs a new file (or an object
    around the rows, which every reader tells from a list). Readers read old files unchanged;
    writers write the same bytes as before the schema existed.
    """

    model_config = ConfigDict(allow_inf_nan=False)

    #: The file name a schema is documented under (``docs/schemas/NAME.schema.json``).
    schema_name: ClassVar[str] = ""

    @classmethod
    def parse(cls: type[L], data: Any, source: str, error: type[Exception]) -> L:
        """``data`` checked against this schema; a mismatch raises ``error`` naming ``source``,
        the row and the field."""
        try:
            return cls.model_validate(data)
        except ValidationError as exc:
            first = exc.errors(include_url=False)[0]["loc"]
            if first and isinstance(first[0], int):
                raise error(f"{source}: row {first[0]}: {describe(exc, skip=1)}") from None
            raise error(f"{source}: {describe(exc)}") from None

    @classmethod
    def read(cls: type[L], path: str | os.PathLike[str], error: type[Exception]) -> L:
        """The checked rows of JSON file ``path`` (the caller checks that it exists)."""
        return cls.parse(read_json(path, error), str(path), error)

    @classmethod
    def build(cls: type[L], data: Any, source: str, error: type[Exception]) -> L:
        """What a writer writes: ``data``, checked (a list file has no version to set)."""
        return cls.parse(data, source, error)

    @property
    def rows(self) -> list[RowT]:
        return self.root

    def dump(self) -> list[dict[str, Any]]:
        """The JSON list: each row's keys that were given, in declaration order."""
        rows: list[dict[str, Any]] = self.model_dump(mode="json", exclude_unset=True, by_alias=True)
        return rows

    def write(self, path: str | os.PathLike[str], *, indent: int = 2) -> Path:
        """Write the file atomically (a reader sees the old file or the new one)."""
        return write_json_atomic(path, self.dump(), indent=indent)


# The location steps pydantic adds for the member of a union it tried (``int``, ``float``,
# ``str``, ``list[int]``, a model's name ...): not fields, so not shown.
_UNION_TAG = re.compile(r"^([a-z-]+(\[.*\])?|[A-Z]\w*)$")
_FIELD = re.compile(r"^[a-z_][a-z0-9_.]*$")


def _location(err: Any, skip: int = 0) -> str:
    parts = []
    for p in err["loc"][skip:]:
        if isinstance(p, str) and _UNION_TAG.match(p) and not _FIELD.match(p):
            continue
        if isinstance(p, str) and p in ("int", "float", "str", "bool", "none"):
            continue
        parts.append(str(p))
    return ".".join(parts)


def _short(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


_EXPECTED = {
    "model_type": "must be an object",
    "model_attributes_type": "must be an object",
    "dict_type": "must be an object",
    "list_type": "must be a list",
    "string_type": "must be a string",
    "bool_type": "must be true or false",
    "int_type": "must be a whole number",
    "float_type": "must be a number",
    "finite_number": "must be a finite number",
}


# The error kinds of the members of a number union (``int | float``).
_FLOAT_KINDS = {"float_type", "float_parsing", "finite_number"}
_NUMBER_KINDS = {"int_type", "int_parsing", "int_from_float", *_FLOAT_KINDS}


def _expected(err: Any) -> str:
    kind, ctx = err["type"], err.get("ctx") or {}
    if kind == "value_error":
        return str(err["msg"]).removeprefix("Value error, ")
    if kind == "literal_error":
        return f"must be {ctx.get('expected')}"
    if kind == "greater_than_equal":
        return f"must be >= {ctx.get('ge')}"
    return _EXPECTED.get(kind, str(err["msg"]))


def describe(exc: ValidationError, skip: int = 0) -> str:
    """The first problem of ``exc`` as ``field 'a.b' must be ..., got VALUE``.

    The members of a union that all failed at one field become one ``... or ...`` message.
    ``skip`` leaves out that many leading steps of the location (a list file's row index,
    which the caller names).
    """
    errors = exc.errors(include_url=False)
    loc = _location(errors[0], skip)
    same = [e for e in errors if e["loc"][:skip] == errors[0]["loc"][:skip]]
    same = [e for e in same if _location(e, skip) == loc]
    kind = same[0]["type"]
    if kind == "missing":
        return f"missing field {loc!r}"
    if kind == "extra_forbidden":
        return f"unknown field {loc!r} (not part of this file's schema)"
    kinds = {e["type"] for e in same}
    if len(same) > 1 and kinds <= _NUMBER_KINDS and kinds & _FLOAT_KINDS:
        # a whole number or any number (``Num``): one message, not one per member
        text = "must be a finite number" if "finite_number" in kinds else "must be a number"
    else:
        texts: list[str] = []
        for e in same:
            if _expected(e) not in texts:
                texts.append(_expected(e))
        text = " or ".join(texts)
    if not loc:  # a check of the whole file: its message says what is wrong
        return text
    return f"field {loc!r} {text}, got {_short(same[0].get('input'))}"
