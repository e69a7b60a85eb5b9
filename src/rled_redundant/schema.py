"""One declaration per component: its parameters, its state parts and its logged signals.

**Parameters** are frozen, keyword-only dataclasses whose fields are made with :func:`param`
(unit, shape, admissible values, meaning). From them come the keys of a scenario file's
table and their checks (type, finiteness, range, size, each message naming the key,
:meth:`Parameters.__post_init__` and :func:`resolve`), the values a law reads (:func:`resolve`
turns a parameters object into a ``NamedTuple`` of floats and arrays sized for the arm:
:func:`values_type`), and the configuration saved with the results (:func:`to_plain`).

**State parts and signals** are ``typing.NamedTuple`` classes each field of which is annotated
``Annotated[float, Part(...)]`` (a scalar) or ``Annotated[np.ndarray, Part(...)]`` — its
:class:`Part` (shape, unit, meaning), and the type a type checker sees; a law builds and reads
them by name. From them come the layout of the flat vector the integrator steps
(:class:`Layout`), the columns of the logs and the names of the results.

Shapes are tuples of integers and dimension names: ``n`` (joints), ``m`` (task
coordinates), ``N``, ``N1`` (nodes of the two networks), ``k`` (anything a component
sizes itself); :class:`Layout` and :func:`resolve` take their values.

This module knows no component: a new controller, subtask or plant declares its own.
"""

from __future__ import annotations

import contextvars
import dataclasses
import enum
import functools
import math
import sys
import types
import typing
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Annotated, Any, Callable, ClassVar, NamedTuple

import numpy as np

from .exceptions import ParameterError, ScenarioError

__all__ = ["Part", "Frequency", "parts", "Layout", "Param", "param", "Parameters", "resolve", "values_type", "to_plain",
           "numbers", "check_values", "sized", "shape_of", "POSITIVE", "NONNEGATIVE", "FINITE", "ANY"]

Shape = tuple  # of int and str


@dataclass(frozen=True)
class Part:
    """A state part or a signal.

    Attributes:
        shape: () for a scalar, (k,) for a vector, (r, c) for a matrix; entries are
            integers or dimension names ("n", "m", "N", "N1", …).
        unit: SI unit, e.g. "A", "N·m", "rad/s" ("-" for none).
        doc: what it is, with the paper's symbol and equation.
        bound: the :class:`~rled_redundant.engine.SimulationOptions` field that bounds its
            magnitude (the largest entry's; a signal's norm), or None: a run whose part exceeds
            it has diverged.
        log: whether a signal is logged (a matrix a law passes on, such as J, is not).
    """

    shape: Shape = ()
    unit: str = "-"
    doc: str = ""
    bound: str | None = None
    log: bool = True


class Frequency(NamedTuple):
    """A frequency that a component's law contains (a reference's coordinate, a disturbance),
    declared so that the verdict can hold it against the step and a sampled controller's rate
    before a run (:func:`~rled_redundant.verdict.resolution`)."""

    what: str
    """What oscillates at it, for messages ("the reference's coordinate 2", "T_d")."""
    omega: float
    """ω [rad/s]."""


def parts(cls: type) -> dict[str, Part]:
    """The :class:`Part` of each field of a ``NamedTuple`` class, in order: from its annotation
    ``Annotated[float, Part(...)]`` (shape ()) or ``Annotated[np.ndarray, Part(...)]``, or a bare
    ``Part(...)`` (which a type checker reads as the field's type: a Part). Read once per class
    (its annotations are evaluated: a composition asks for them dozens of times)."""
    return dict(_parts(cls))


@functools.lru_cache(maxsize=512)
def _parts(cls: type) -> dict[str, Part]:
    hints = cls.__annotations__  # a class's own (an empty dict when it has none)
    scope = vars(sys.modules[cls.__module__])
    out = {}
    for name in cls._fields:
        hint = hints.get(name)
        if isinstance(hint, typing.ForwardRef):
            hint = hint.__forward_arg__
        if isinstance(hint, str):  # the module has `from __future__ import annotations`
            hint = eval(hint, scope)  # noqa: S307 — the class's own annotation
        out[name] = _part(f"{cls.__name__}.{name}", hint)
    return out


def _part(where: str, hint) -> Part:
    """The :class:`Part` an annotation declares, its type checked against its shape."""
    if isinstance(hint, Part):
        return hint
    args = typing.get_args(hint) if typing.get_origin(hint) is Annotated else ()
    found = [a for a in args[1:] if isinstance(a, Part)]
    if len(found) != 1:
        raise TypeError(f"{where} must be annotated with a Part (shape, unit, doc), e.g. "
                        f"Annotated[np.ndarray, Part((\"n\",), \"rad\", \"...\")]; got {hint!r}.")
    part, base = found[0], args[0]
    wanted = float if part.shape == () else np.ndarray
    if (typing.get_origin(base) or base) is not wanted:
        raise TypeError(f"{where}: a part of shape {part.shape} is {'a float' if wanted is float else 'an array'}; "
                        f"annotate it Annotated[{'float' if wanted is float else 'np.ndarray'}, Part(...)], "
                        f"not Annotated[{base.__name__ if isinstance(base, type) else base}, ...].")
    return part


@functools.lru_cache(maxsize=512)
def _type_hints(cls: type) -> dict:
    """``typing.get_type_hints(cls)``, evaluated once per class (each table of a scenario asks)."""
    return typing.get_type_hints(cls)


def shape_of(shape: Shape, dims: Mapping[str, int], where: str) -> tuple[int, ...]:
    """``shape`` with its dimension names replaced by their values in ``dims``."""
    out = []
    for d in shape:
        if isinstance(d, str):
            if d not in dims:
                raise ParameterError(f"{where}: the dimension '{d}' is not known here (known: {sorted(dims)}).")
            out.append(int(dims[d]))
        else:
            out.append(int(d))
    return tuple(out)


class Layout:
    """Where the parts of a ``NamedTuple`` class of :class:`Part` sit in a flat vector.

    ``Layout(cls, dims, start)``: part after part from ``start`` on, each taking
    ``prod(shape)`` entries (a scalar one); ``select`` keeps only the parts it names.
    :attr:`offsets` is the same as integers — ``(start, stop, rows, cols)`` for each part —
    for the engine's generated glue.
    """

    def __init__(self, cls: type, dims: Mapping[str, int], start: int = 0, select: Sequence[str] | None = None) -> None:
        self.cls = cls
        self.parts = parts(cls)
        self.shapes: dict[str, tuple[int, ...]] = {}
        self.slices: dict[str, slice] = {}
        k = start
        rows = []
        for name, part in self.parts.items():
            if select is not None and name not in select:
                continue
            shape = shape_of(part.shape, dims, f"{cls.__name__}.{name}")
            if len(shape) > 2:
                raise TypeError(f"{cls.__name__}.{name}: parts have at most two dimensions, got {shape}.")
            size = int(np.prod(shape)) if shape else 1
            self.shapes[name], self.slices[name] = shape, slice(k, k + size)
            padded = (*shape, 1, 1)[:2] if shape else (1, 1)
            rows.append((k, k + size, padded[0], padded[1]))
            k += size
        self.start, self.stop = start, k
        self.size = k - start
        self.offsets = np.array(rows, dtype=np.int64).reshape(-1)

    def unpack(self, flat: np.ndarray):
        """The parts of ``flat`` as a ``cls`` of views (scalars as floats)."""
        values = {}
        for name, shape in self.shapes.items():
            s = self.slices[name]
            values[name] = float(flat[s.start]) if shape == () else flat[s].reshape(shape)
        return self.cls(**values)

    def pack(self, value, out: np.ndarray | None = None) -> np.ndarray:
        """Write the parts of ``value`` (a ``cls`` or a mapping) into ``out`` (a new vector of
        :attr:`stop` entries if None); the shape of each is checked, by name."""
        if out is None:
            out = np.zeros(self.stop)
        get = value.get if isinstance(value, Mapping) else (lambda k: getattr(value, k))
        for name, shape in self.shapes.items():
            arr = np.asarray(get(name), dtype=float)
            if arr.shape != shape and not (arr.ndim == 0 and shape == ()):
                raise ParameterError(f"{self.cls.__name__}.{name} must have shape {shape}, got {arr.shape}.")
            out[self.slices[name]] = arr.reshape(-1)
        return out

    def columns(self, rows: np.ndarray) -> dict[str, np.ndarray]:
        """Each part of every row of ``rows`` (K × stop), shape (K, *shape), new arrays."""
        return {name: np.ascontiguousarray(rows[:, self.slices[name]]).reshape(rows.shape[0], *shape)
                for name, shape in self.shapes.items()}


# ---- parameters

POSITIVE, NONNEGATIVE, FINITE, ANY = "positive", "nonnegative", "finite", "any"
_CHECKS = {
    POSITIVE: (lambda a: bool(np.all(a > 0) and np.all(np.isfinite(a))), "positive and finite"),
    NONNEGATIVE: (lambda a: bool(np.all(a >= 0) and np.all(np.isfinite(a))), ">= 0 and finite"),
    FINITE: (lambda a: bool(np.all(np.isfinite(a))), "finite"),
    ANY: (lambda a: bool(not np.any(np.isnan(a))), "a number (not NaN)"),
}


@dataclass(frozen=True)
class Param:
    """What :func:`param` records of a parameter: its shape (None: any length, or a scalar
    field of another type), unit, admissible values (a check name or a predicate with its
    description), meaning, and whether None is admissible."""

    shape: Shape | None
    unit: str
    doc: str
    check: str | tuple[Callable[[np.ndarray], bool], str]
    optional: bool


def param(default: Any = dataclasses.MISSING, *, shape: Shape | None = (), unit: str = "-", doc: str = "",
          check: str | tuple = FINITE, optional: bool = False):
    """A field of a :class:`Parameters` dataclass.

    Args:
        default: the value when a scenario leaves the key out (a number, a tuple, a string,
            an enum value, a nested :class:`Parameters`; MISSING: required).
        shape: () a number; (k,) or ("n",) a vector, for which a single number is repeated;
            (r, c) a matrix; None: not an array (a string, a bool, an enum, a nested table).
        unit: SI unit, written in error messages and documentation.
        doc: the paper's symbol and equation.
        check: POSITIVE, NONNEGATIVE, FINITE, ANY, or ``(predicate, "description")``.
        optional: None is admissible (a feature turned off).
    """
    meta = {"param": Param(shape=shape, unit=unit, doc=doc, check=check, optional=optional)}
    if isinstance(default, Parameters):
        return dataclasses.field(default_factory=lambda: default, metadata=meta)
    if isinstance(default, dict):
        return dataclasses.field(default_factory=lambda: dict(default), metadata=meta)
    return dataclasses.field(default=default, metadata=meta)


def _meta(f: dataclasses.Field) -> Param | None:
    return f.metadata.get("param")


def _is_number(x) -> bool:
    return isinstance(x, (int, float, np.integer, np.floating)) and not isinstance(x, (bool, np.bool_))


def _number_array(value, key: str, unit: str) -> np.ndarray:
    """``value`` (a number or nested sequences of numbers) as a float array; a string, a
    bool or another type is an error naming ``key``."""
    def bad(what):
        return ParameterError(f"{key} = {value!r}: {what}; give a number{f' in {unit}' if unit not in ('', '-') else ''}"
                              " (or a list of numbers).")

    if isinstance(value, str):
        raise bad("a string is not a number (write it without quotes or a unit)")
    if isinstance(value, (bool, np.bool_)):
        raise bad("true/false is not a number")
    if _is_number(value):
        return np.asarray(float(value))
    if isinstance(value, np.ndarray):
        if value.dtype.kind not in "fiu":
            raise bad(f"an array of {value.dtype} is not numbers")
        return value.astype(float)
    if isinstance(value, Sequence):
        items = [_number_array(v, key, unit) for v in value]
        try:
            return np.array(items, dtype=float)
        except ValueError:
            raise bad("the rows have different lengths") from None
    raise bad(f"a {type(value).__name__} is not a number")


def check_values(arr: np.ndarray, check, key: str, unit: str = "-") -> None:
    """Raise :class:`ParameterError` naming ``key`` unless every entry of ``arr`` passes
    ``check`` (POSITIVE, NONNEGATIVE, FINITE, ANY or ``(predicate, "description")``)."""
    test, what = _CHECKS[check] if isinstance(check, str) else check
    if not test(arr):
        shown = f" [{unit}]" if unit not in ("", "-") else ""
        raise ParameterError(f"{key} = {arr.tolist()}{shown}: every entry must be {what}.")


def numbers(value, key: str, unit: str = "-", check=FINITE, ndim: int | None = None) -> float | tuple:
    """``value`` checked as a number (``ndim`` 0) or an array of at most ``ndim`` dimensions
    (a single number is always admissible), as a float or nested tuples."""
    arr = _number_array(value, key, unit)
    if ndim == 0 and arr.ndim != 0:
        raise ParameterError(f"{key} = {value!r}: give one number, not a list.")
    if ndim is not None and arr.ndim > ndim:
        raise ParameterError(f"{key}: expected at most {ndim} dimension(s), got shape {arr.shape}.")
    check_values(arr, check, key, unit)
    return float(arr) if arr.ndim == 0 else tuple(arr.tolist())


_KEY: contextvars.ContextVar = contextvars.ContextVar("rled_redundant_key", default=None)


def _nested_class(hint) -> type | None:
    """The Parameters class a field's annotation names (also inside ``X | None``), or None."""
    for candidate in (typing.get_args(hint) or (hint,)):
        if isinstance(candidate, type) and issubclass(candidate, Parameters):
            return candidate
    return None


class Parameters:
    """Base of the parameter dataclasses: checks every :func:`param` field on construction.

    Each subclass gets, when it is defined, the ``NamedTuple`` class its laws read it as
    (:func:`values_type`), as the attribute ``<Name>Values`` of its module — so that pickle
    (numba's cache of compiled code) finds it by name in any process that imports the module.

    A number or a list is checked for its type, finiteness and range now, and for its size
    when :func:`resolve` sizes it for an arm; a nested table is a :class:`Parameters`
    itself; a string field with an enum annotation must be one of its values. ``_key``
    (set by the scenario loader) is the scenario key of this table, for messages.
    """

    #: the names of its :func:`param` fields, its bases' first (set for each subclass)
    _param_names: ClassVar[tuple[str, ...]] = ()
    #: its :func:`values_type` (set for each subclass)
    _values_type: ClassVar[type]
    #: the scenario key of this table (:meth:`with_key`, on the instance), None until given
    _key: str | None = None

    def __init_subclass__(cls, **kwargs) -> None:
        super().__init_subclass__(**kwargs)
        names = list(cls._param_names)
        for name in cls.__dict__.get("__annotations__", {}):
            value = cls.__dict__.get(name)
            if isinstance(value, dataclasses.Field) and "param" in value.metadata and name not in names:
                names.append(name)
        cls._param_names = tuple(names)
        type_name = f"{cls.__name__}Values"
        module = sys.modules[cls.__module__]
        values = typing.NamedTuple(type_name, [(n, Any) for n in names])
        values.__module__ = cls.__module__
        setattr(module, type_name, values)
        cls._values_type = values

    def __post_init__(self) -> None:
        hints = _type_hints(type(self))
        for f in dataclasses.fields(self):
            meta = _meta(f)
            if meta is None:
                continue
            key = f"{self.key()}.{f.name}"
            value = getattr(self, f.name)
            if value is None:
                if not meta.optional:
                    raise ParameterError(f"{key} is required here (no value given).")
                continue
            if isinstance(value, Parameters):
                continue  # checked itself
            kind = hints.get(f.name)
            enum_cls = next((a for a in typing.get_args(kind) or (kind,)
                             if isinstance(a, type) and issubclass(a, enum.Enum)), None)
            if enum_cls is not None:
                try:
                    object.__setattr__(self, f.name, enum_cls(value))
                except ValueError:
                    raise ParameterError(f"{key} = {value!r} is not one of "
                                         f"{[e.value for e in enum_cls]}.") from None
            elif meta.shape is None:
                if isinstance(f.default, bool) and not isinstance(value, (bool, np.bool_)):
                    raise ParameterError(f"{key} = {value!r}: give true or false.")
                if isinstance(f.default, str) and not isinstance(value, str) and kind is str:
                    raise ParameterError(f"{key} = {value!r}: give a string.")
                if isinstance(f.default, int) and not isinstance(f.default, bool):
                    if not (isinstance(value, (int, np.integer)) and not isinstance(value, bool)):
                        raise ParameterError(f"{key} = {value!r}: give a whole number.")
                if isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, (bool, np.bool_)):
                    check_values(np.asarray(float(value)), meta.check, key, meta.unit)
            else:
                value = numbers(value, key, meta.unit, meta.check, len(meta.shape))
                fixed = all(isinstance(d, int) for d in meta.shape)
                if fixed and meta.shape and not isinstance(value, float) and np.shape(value) != tuple(meta.shape):
                    raise ParameterError(f"{key} = {list(value)}: give {'×'.join(map(str, meta.shape))} numbers "
                                         f"(got shape {np.shape(value)}).")
                object.__setattr__(self, f.name, value)

    def key(self) -> str:
        """The scenario key of this table (e.g. ``controller``), for messages."""
        return self._key or _KEY.get() or type(self).__name__

    @classmethod
    def from_table(cls, table: Mapping, key: str):
        """A ``cls`` from a scenario's table ``key``: a key it does not take is refused by name
        (with those it takes), a nested table is built as its own parameters, every value is
        checked, and every message names the scenario key."""
        if not isinstance(table, Mapping):
            raise ScenarioError(f"[{key}] must be a table of keys and values, got {type(table).__name__} {table!r}.")
        fields = {f.name: f for f in dataclasses.fields(cls) if _meta(f) is not None}
        unknown = sorted(set(table) - set(fields))
        if unknown:
            raise ScenarioError(f"Unknown key(s) {', '.join(f'{key}.{u}' for u in unknown)}; [{key}] takes: "
                                f"{', '.join(sorted(fields))}.")
        hints = _type_hints(cls)
        kwargs = {}
        for name, value in table.items():
            nested = _nested_class(hints.get(name))
            if nested is not None and isinstance(value, Mapping):
                value = nested.from_table(value, f"{key}.{name}")
            elif nested is not None and not isinstance(value, (nested, type(None))):
                raise ScenarioError(f"{key}.{name} must be a table (e.g. {{ key = value }}), got {value!r}.")
            kwargs[name] = value
        missing = [f"{key}.{n}" for n, f in fields.items() if n not in kwargs
                   and f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING]
        if missing:
            raise ScenarioError(f"[{key}] is missing {', '.join(missing)}.")
        token = _KEY.set(key)
        try:
            return cls(**kwargs).with_key(key)
        finally:
            _KEY.reset(token)

    @classmethod
    def fields_doc(cls) -> list[tuple[str, Param, Any]]:
        """``(name, Param, default)`` of every parameter, for help texts and documentation."""
        return [(f.name, _meta(f), f.default if f.default is not dataclasses.MISSING else (
            f.default_factory() if f.default_factory is not dataclasses.MISSING else None))
            for f in dataclasses.fields(cls) if _meta(f) is not None]

    def with_key(self, key: str):
        """This table, its messages naming ``key`` (it keeps it through ``replace``)."""
        object.__setattr__(self, "_key", key)
        return self

    def replace(self, **changes):
        """A copy with some fields changed (checked again, its messages naming this table's key)."""
        token = _KEY.set(self._key or _KEY.get())
        try:
            new = dataclasses.replace(self, **changes)
        finally:
            _KEY.reset(token)
        return new.with_key(self.key()) if self._key is not None else new

    def law_values(self, dims: Mapping[str, int], key: str, meta: Param | None = None):
        """What a law reads of this table when it is another's field (``meta`` that field's
        :class:`Param`): its :func:`resolve` (a subclass with its own values overrides it)."""
        return resolve(self, dims, key)


def sized(value, shape: Shape, dims: Mapping[str, int], key: str) -> np.ndarray:
    """``value`` as an array of ``shape`` (dimension names from ``dims``); a single number is
    repeated, another size is an error naming ``key``."""
    target = shape_of(shape, dims, key)
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 0 and target:
        return np.full(target, float(arr))
    if arr.shape != target:
        names = "×".join(f"{d}" if isinstance(d, str) else str(d) for d in shape)
        raise ParameterError(f"{key} has shape {arr.shape} but needs {target} ({names}) for this arm; "
                             f"give {int(np.prod(target))} entries, or one number for all.")
    return arr.copy()


def values_type(cls: type) -> type:
    """The ``NamedTuple`` class a law reads a ``cls`` parameters object as (made with the class,
    see :meth:`Parameters.__init_subclass__`): the same field names, numbers as floats, vectors
    as arrays, enums as their value, nested tables as what their
    :meth:`Parameters.law_values` returns (by default their own values type)."""
    return cls._values_type


def resolve(params: Parameters, dims: Mapping[str, int], key: str | None = None):
    """``params`` as its :func:`values_type`, each array sized for ``dims`` (a single number
    repeated; a wrong size is an error naming the key). A None (a feature turned off)
    becomes NaN for a number and an empty array for a vector."""
    key = key or params.key()
    values = {}
    for f in dataclasses.fields(params):
        meta = _meta(f)
        if meta is None:
            continue
        value, where = getattr(params, f.name), f"{key}.{f.name}"
        if isinstance(value, Parameters):
            values[f.name] = value.law_values(dims, where, meta)
        elif isinstance(value, enum.Enum):
            values[f.name] = value.value
        elif isinstance(value, (bool, np.bool_)):
            values[f.name] = bool(value)
        elif meta.shape is None:
            values[f.name] = value
        elif value is None:
            values[f.name] = math.nan if meta.shape == () else np.zeros(0)
        elif meta.shape == ():
            values[f.name] = float(value)
        else:
            values[f.name] = sized(value, meta.shape, dims, where)
    return values_type(type(params))(**values)


def to_plain(obj):
    """``obj`` (parameters, enums, arrays, nested) as JSON-serialisable data."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {f.name: to_plain(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    if isinstance(obj, enum.Enum):
        return obj.value
    if isinstance(obj, (list, tuple)):
        return [to_plain(x) for x in obj]
    if isinstance(obj, dict):
        return {str(k): to_plain(v) for k, v in obj.items()}
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, (np.floating, np.integer, np.bool_)):
        return obj.item()
    if callable(obj):  # a function, method or class by its name; another callable by its type's
        named = obj if isinstance(obj, (type, types.FunctionType, types.BuiltinFunctionType, types.MethodType)) \
            else type(obj)
        return f"<callable {named.__module__}.{named.__qualname__}>"
    return obj
