"""One parameter table per node: declaration, validation, ``--help`` and README table.

Every node of the stack describes its parameters as a :class:`ParamTable` of
:class:`Param` entries (name, typed default, description, valid values). The table

* declares each parameter with a ``ParameterDescriptor`` that carries the description,
  the type, the range (``floating_point_range`` / ``integer_range``) and the other
  constraints in words, so ``ros2 param describe`` tells a user what is valid;
* validates every value at start-up and on ``set_parameters`` and names each bad one
  (:class:`ParameterError`); an int given for a float parameter (``-p rate_hz:=50``)
  is accepted as that float;
* renders the node's ``--help`` and the parameter table of its README (a test keeps
  the README in step, ``python -m hexapod_bringup.param_docs --write`` rewrites it).

Pure Python: the ROS message types are imported only where a descriptor is built, and a
node is passed in, never imported, so tests drive the validation directly.
"""

from __future__ import annotations

import array
import dataclasses
import math
import re
from typing import Any, Callable, Iterable, Mapping, Sequence

#: What a value of each type must be, in words.
_TYPE_WORDS = {bool: 'true or false', int: 'an integer', float: 'a finite number',
               str: 'a string'}
#: Largest integer a ROS integer range can hold.
_INT_MAX = 2 ** 63 - 1


class ParameterError(ValueError):
    """A parameter value the node cannot run with; the message names each bad one."""


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


@dataclasses.dataclass(frozen=True)
class Param:
    """One parameter: the default fixes its type; the rest says what is valid and why.

    Types: bool, int, float, str, or a list of one of these (the default's first
    element decides; a list default must not be empty).
    """

    #: Parameter name (dotted for a nested YAML section, e.g. ``sensors.seed``).
    name: str
    #: Typed default.
    default: Any
    #: One line: what it does, with its unit.
    description: str
    #: Smallest valid value (of each element for a list), or None.
    low: float | None = None
    #: Largest valid value (of each element for a list), or None.
    high: float | None = None
    #: The low bound itself is invalid (``> low`` rather than ``>= low``).
    open_low: bool = False
    #: The high bound itself is invalid (``< high`` rather than ``<= high``).
    open_high: bool = False
    #: The only valid values, or None.
    choices: tuple[Any, ...] | None = None
    #: Exact length of a list value, or None for any length >= 1.
    length: int | None = None
    #: Further check: returns the (converted) value or raises ValueError saying why.
    check: Callable[[Any], Any] | None = None
    #: Words for what ``check`` demands (shown by ``--help`` and the descriptor).
    rule: str = ''
    #: False: may be changed at run time (the node's callback validates it).
    read_only: bool = True

    def __post_init__(self) -> None:
        if isinstance(self.default, (list, tuple)) and not self.default:
            raise ValueError(f'{self.name}: a list default must not be empty')
        if self.choices is None and self.check is None:
            return
        try:
            self.validate(self.default)
        except ParameterError as exc:
            raise ValueError(f'invalid default: {exc}') from None

    # --- type -------------------------------------------------------------------------
    @property
    def is_list(self) -> bool:
        return isinstance(self.default, (list, tuple))

    @property
    def element_type(self) -> type:
        """bool, int, float or str: the scalar type of the value or of its elements."""
        sample = self.default[0] if self.is_list else self.default
        return bool if isinstance(sample, bool) else type(sample)

    @property
    def type_name(self) -> str:
        """The type as ROS names it (``double``, ``string[]``, ...)."""
        base = {bool: 'bool', int: 'integer', float: 'double', str: 'string'}[self.element_type]
        return base + '[]' if self.is_list else base

    def _range_text(self) -> str:
        """The numeric range in words ('' when unbounded)."""
        low, high = _bound(self.low), _bound(self.high)
        if self.low is not None and self.high is not None:
            left, right = '(' if self.open_low else '[', ')' if self.open_high else ']'
            return f'in {left}{low}, {high}{right}'
        if self.low is not None:
            return f'{">" if self.open_low else ">="} {low}'
        if self.high is not None:
            return f'{"<" if self.open_high else "<="} {high}'
        return ''

    def constraints(self) -> str:
        """Everything that is valid, in words ('' when any value of the type is)."""
        parts = []
        if self._range_text():
            parts.append(('each ' if self.is_list else '') + self._range_text())
        if self.choices is not None:
            parts.append('one of ' + ', '.join(str(c) for c in self.choices))
        if self.length is not None:
            parts.append(f'{self.length} elements')
        if self.rule:
            parts.append(self.rule)
        return '; '.join(parts)

    # --- validation -------------------------------------------------------------------
    def _scalar(self, value: Any) -> Any:
        """``value`` as the element type, range-checked; ParameterError if not."""
        kind = self.element_type
        if kind is bool:
            ok = isinstance(value, bool)
        elif kind is int:
            ok = isinstance(value, int) and not isinstance(value, bool)
        elif kind is float:
            ok = _is_number(value) and math.isfinite(value)
            value = float(value) if ok else value
        else:
            ok = isinstance(value, str)
        if not ok:
            raise ParameterError(f'must be {_TYPE_WORDS[kind]}, got {value!r}')
        if kind in (int, float):
            below = self.low is not None and (value <= self.low if self.open_low
                                              else value < self.low)
            above = self.high is not None and (value >= self.high if self.open_high
                                               else value > self.high)
            if below or above:
                raise ParameterError(f'must be {self._range_text()}, got {value!r}')
        if self.choices is not None and value not in self.choices:
            raise ParameterError(f'must be one of {list(self.choices)}, got {value!r}')
        return value

    def validate(self, value: Any) -> Any:
        """The value converted to the parameter's type (int -> float, array -> list).

        Raises :class:`ParameterError` (message prefixed with the name) when invalid.
        """
        try:
            if self.is_list:
                if not isinstance(value, (list, tuple, array.array)) or not len(value):
                    raise ParameterError(f'must be a non-empty list of '
                                         f'{self.type_name[:-2]}, got {value!r}')
                if self.length is not None and len(value) != self.length:
                    raise ParameterError(f'must have {self.length} elements, '
                                         f'got {len(value)}: {list(value)!r}')
                converted: Any = []
                for k, element in enumerate(value):
                    try:
                        converted.append(self._scalar(element))
                    except ParameterError as exc:
                        raise ParameterError(f'[{k}] {exc}') from None
            else:
                converted = self._scalar(value)
            if self.check is not None:
                try:
                    converted = self.check(converted)
                except ValueError as exc:
                    raise ParameterError(str(exc)) from None
        except ParameterError as exc:
            raise ParameterError(f'{self.name} {exc}') from None
        return converted

    # --- ROS --------------------------------------------------------------------------
    def descriptor(self) -> Any:
        """The ``rcl_interfaces/ParameterDescriptor`` that ``declare_parameter`` gets.

        Dynamic typing: ROS would refuse ``-p rate_hz:=50`` for a double before our own
        check could accept it as 50.0 or explain what is wrong; the type is in
        ``additional_constraints`` and :meth:`validate` enforces it.
        """
        from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor

        constraints = self.constraints()
        desc = ParameterDescriptor(
            name=self.name, description=self.description, read_only=self.read_only,
            dynamic_typing=True,
            additional_constraints=f'{self.type_name}' + (f'; {constraints}'
                                                          if constraints else ''))
        if self.element_type is float and (self.low is not None or self.high is not None):
            desc.floating_point_range = [FloatingPointRange(
                from_value=-math.inf if self.low is None else float(self.low),
                to_value=math.inf if self.high is None else float(self.high))]
        elif self.element_type is int and (self.low is not None or self.high is not None):
            low = -_INT_MAX if self.low is None else (
                math.floor(self.low) + 1 if self.open_low else math.ceil(self.low))
            high = _INT_MAX if self.high is None else (
                math.ceil(self.high) - 1 if self.open_high else math.floor(self.high))
            desc.integer_range = [IntegerRange(from_value=int(low), to_value=int(high), step=1)]
        return desc


def _bound(value: float | None) -> str:
    """A range bound as written in the table: integers whole (65536), floats short (0.1)."""
    if value is None:
        return ''
    return str(int(value)) if float(value).is_integer() else f'{value:g}'


def _render(value: Any) -> str:
    """A value as YAML / ``-p`` would spell it."""
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, str):
        return repr(value)
    if isinstance(value, (list, tuple)):
        return '[' + ', '.join(_render(v) for v in value) + ']'
    return repr(value)  # a float's shortest exact form (0.02, 1.0, 1e-06)


#: Markers around a node's generated table in its package README.
_BEGIN = '<!-- parameters: {node} (generated from the node\'s table; do not edit) -->'
_END = '<!-- end of parameters: {node} -->'


@dataclasses.dataclass(frozen=True)
class ParamTable:
    """Every parameter of one node, in the order of its ``config/*.yaml``."""

    #: Default node name (``__node`` remaps it).
    node: str
    #: ``ros2 run`` package and executable, for ``--help``.
    package: str
    executable: str
    #: What the node does, for ``--help`` (a few lines).
    summary: str
    params: tuple[Param, ...]

    def __post_init__(self) -> None:
        names = [p.name for p in self.params]
        if len(set(names)) != len(names):
            raise ValueError(f'{self.node}: duplicate parameter names')

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(p.name for p in self.params)

    def __getitem__(self, name: str) -> Param:
        for p in self.params:
            if p.name == name:
                return p
        raise KeyError(name)

    def defaults(self, **overrides: Any) -> dict[str, Any]:
        """Every default, with ``overrides`` (unknown names are a ParameterError)."""
        values = {p.name: p.default for p in self.params}
        unknown = sorted(set(overrides) - set(values))
        if unknown:
            raise ParameterError(f'{self.node}: unknown parameters {unknown}')
        values.update(overrides)
        return values

    def validate(self, values: Mapping[str, Any]) -> dict[str, Any]:
        """All values checked and converted (defaults for missing names).

        Raises :class:`ParameterError` naming every unknown or invalid one.
        """
        problems = [f'unknown parameter {name!r}' for name in sorted(set(values)
                                                                     - set(self.names))]
        out: dict[str, Any] = {}
        for p in self.params:
            try:
                out[p.name] = p.validate(values.get(p.name, p.default))
            except ParameterError as exc:
                problems.append(str(exc))
        if problems:
            raise ParameterError('; '.join(problems))
        return out

    # --- ROS --------------------------------------------------------------------------
    def declare(self, node: Any, on_change: Callable[[dict[str, Any]], str] | None = None
                ) -> dict[str, Any]:
        """Declare every parameter on ``node``; return the validated values.

        Values given with ``-p`` or ``--params-file`` are checked here (ParameterError
        names each bad one; the node is destroyed before it propagates). Parameters that
        are not read-only are checked again on every ``set_parameters``;
        ``on_change(new_values)`` may then refuse with a reason (non-empty string) or
        accept ('').
        """
        from rclpy.exceptions import (InvalidParameterTypeException,
                                      InvalidParameterValueException)
        from rclpy.node import Node

        raw: dict[str, Any] = {}
        problems = []
        for p in self.params:
            try:
                raw[p.name] = node.declare_parameter(p.name, p.default, p.descriptor()).value
            except (InvalidParameterTypeException, InvalidParameterValueException) as exc:
                problems.append(f'{p.name}: {exc}')
        try:
            if problems:
                raise ParameterError('; '.join(problems))
            values = self.validate(raw)
        except ParameterError:
            # The refused node is torn down now: left to the garbage collector, a half-built
            # node is destroyed at a random later moment with the GIL held, where Fast DDS
            # waits for a listener thread that waits for the GIL (a test process hung).
            # rclpy's own teardown: a node class's override expects a finished __init__.
            Node.destroy_node(node)
            raise
        node.add_on_set_parameters_callback(
            lambda changes: self._on_set(node, changes, on_change))
        return values

    def _on_set(self, node: Any, changes: Sequence[Any],
                on_change: Callable[[dict[str, Any]], str] | None) -> Any:
        from rcl_interfaces.msg import SetParametersResult

        ours = [c for c in changes if c.name in self.names]
        if not ours:
            return SetParametersResult(successful=True)
        current = {name: node.get_parameter(name).value for name in self.names}
        current.update({c.name: c.value for c in ours})
        try:
            values = self.validate(current)
        except ParameterError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        reason = on_change(values) if on_change is not None else ''
        return SetParametersResult(successful=not reason, reason=reason)

    # --- documentation ----------------------------------------------------------------
    def help_text(self) -> str:
        """The node's ``--help``: usage, summary and every parameter."""
        lines = [f'usage: ros2 run {self.package} {self.executable} '
                 f'[--ros-args [-p NAME:=VALUE]... [--params-file FILE]]', '',
                 self.summary.strip(), '', 'parameters (default; valid values):']
        for p in self.params:
            valid = p.constraints()
            lines.append(f'  {p.name} ({p.type_name}, default {_render(p.default)}'
                         + (f'; {valid})' if valid else ')')
                         + ('' if p.read_only else ' [settable at run time]'))
            lines.append(f'      {p.description}')
        lines += ['', 'exit status: 0 stopped (signal or shutdown), 1 failed while running, '
                  '2 refused to start (arguments, parameters, model or device set-up)']
        return '\n'.join(lines)

    def markdown(self) -> str:
        """The README table, between the markers a test looks for."""
        rows = [_BEGIN.format(node=self.node), '',
                '| parameter | type | default | valid values | description |',
                '| --- | --- | --- | --- | --- |']
        for p in self.params:
            cells = (f'`{p.name}`', p.type_name, f'`{_render(p.default)}`',
                     p.constraints() or 'any', p.description
                     + ('' if p.read_only else ' (settable at run time)'))
            rows.append('| ' + ' | '.join(c.replace('|', '\\|') for c in cells) + ' |')
        rows += ['', _END.format(node=self.node)]
        return '\n'.join(rows)

    def readme_section(self, text: str) -> str | None:
        """The generated section as it stands in a README ``text``; None if absent."""
        begin, end = _BEGIN.format(node=self.node), _END.format(node=self.node)
        match = re.search(re.escape(begin) + '.*?' + re.escape(end), text, re.S)
        return match.group(0) if match else None

    def update_readme(self, text: str) -> str:
        """``text`` with its generated section replaced (appended if there is none)."""
        current = self.readme_section(text)
        if current is None:
            return text.rstrip('\n') + '\n\n## Parameters\n\n' + self.markdown() + '\n'
        return text.replace(current, self.markdown())


def flatten(tree: Mapping[str, Any], prefix: str = '') -> dict[str, Any]:
    """Nested parameter dictionaries -> dotted names, as ROS 2 reads a params file."""
    flat: dict[str, Any] = {}
    for key, value in tree.items():
        if isinstance(value, Mapping):
            flat.update(flatten(value, f'{prefix}{key}.'))
        else:
            flat[f'{prefix}{key}'] = value
    return flat


def covariance3x3(values: Iterable[float]) -> list[float]:
    """Check a row-major 3x3 covariance: 9 finite values, symmetric, diagonal >= 0.

    A :attr:`Param.check` for the sensor_msgs/Imu covariances of imu_node and sim_bridge.
    """
    values = [float(v) for v in values]
    if len(values) != 9 or not all(math.isfinite(v) for v in values):
        raise ValueError(f'must be 9 finite numbers (row-major 3x3), got {values}')
    for i in range(3):
        if values[4 * i] < 0.0:
            raise ValueError(f'diagonal element {i} is negative ({values[4 * i]})')
        for j in range(i + 1, 3):
            a, b = values[3 * i + j], values[3 * j + i]
            if abs(a - b) > 1e-12 * max(1.0, abs(a), abs(b)):
                raise ValueError(f'is not symmetric: [{i}][{j}]={a} vs [{j}][{i}]={b}')
    return values


def diagonal3x3(*variances: float) -> list[float]:
    """Row-major 3x3 matrix with ``variances`` on the diagonal."""
    return [variances[i // 4] if i % 4 == 0 else 0.0 for i in range(9)]


COVARIANCE_RULE = 'row-major 3x3: 9 finite numbers, symmetric, diagonal >= 0'
