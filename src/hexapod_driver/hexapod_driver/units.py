"""Per-model unit conversions between Dynamixel raw values and SI joint units.

Sources (ROBOTIS e-Manual, X-series control tables and specifications):

* Present/Goal Position: 4096 pulses per revolution (0.088 deg), 2048 = the centre of
  the range, which this project takes as 0 rad of the servo horn.
* Present Velocity: 0.229 rev/min per unit.
* Present/Goal Current and Current Limit: 2.69 mA per unit (XM430 / XM540).
* Torque from current: a linear model through the origin fitted to the stall point at
  12 V, ``k_t = stall torque / stall current`` (XM430-W350: 4.1 N m at 2.3 A, so
  1.78 N m/A). The real curve is not linear at low current (friction, gear losses);
  the fit is exact at stall and is what the policy was trained against.

The table is configurable: :func:`load_models` reads more models (or overrides) from a
YAML mapping of the same fields. No rclpy, no I/O beyond that optional file read.
"""

from __future__ import annotations

import dataclasses
import math
import pathlib
from typing import Any, Mapping

import numpy as np
import yaml

TWO_PI = 2.0 * math.pi
RPM_TO_RAD_S = TWO_PI / 60.0


class UnitsError(ValueError):
    """An unknown model, or a model description that does not make sense."""


@dataclasses.dataclass(frozen=True)
class ServoModel:
    """Constants of one Dynamixel model (units per LSB and the torque model)."""

    name: str
    model_number: int
    stall_torque: float  #: N m at the reference voltage
    stall_current: float  #: A at the reference voltage
    current_limit_max: int  #: largest Current Limit (38) value
    current_unit: float = 2.69e-3  #: A per LSB
    velocity_unit_rpm: float = 0.229  #: rev/min per LSB
    position_resolution: int = 4096  #: pulses per revolution
    position_center: int = 2048  #: raw value read as 0 rad
    min_fast_sync_firmware: int = 45  #: first firmware with Fast Sync Read

    def __post_init__(self) -> None:
        positive = ('stall_torque', 'stall_current', 'current_unit', 'velocity_unit_rpm')
        for name in positive:
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise UnitsError(f'servo model {self.name}: {name} must be > 0, got {value!r}')
        for name in ('model_number', 'current_limit_max', 'position_resolution'):
            value = getattr(self, name)
            if not (isinstance(value, int) and value > 0):
                raise UnitsError(f'servo model {self.name}: {name} must be a positive int, '
                                 f'got {value!r}')

    @property
    def torque_constant(self) -> float:
        """N m per A of the linear torque model."""
        return self.stall_torque / self.stall_current

    @property
    def max_torque(self) -> float:
        """Torque at the largest Current Limit (N m)."""
        return self.current_limit_max * self.current_unit * self.torque_constant

    # --- raw -> SI -------------------------------------------------------------------
    def position_to_rad(self, raw: Any) -> np.ndarray:
        """Servo-horn angle (rad) of Present Position values."""
        return (np.asarray(raw, dtype=np.float64) - self.position_center) * (
            TWO_PI / self.position_resolution)

    def velocity_to_rad_s(self, raw: Any) -> np.ndarray:
        """Horn speed (rad/s) of Present Velocity values."""
        return np.asarray(raw, dtype=np.float64) * (self.velocity_unit_rpm * RPM_TO_RAD_S)

    def current_to_amps(self, raw: Any) -> np.ndarray:
        return np.asarray(raw, dtype=np.float64) * self.current_unit

    def current_to_torque(self, raw: Any) -> np.ndarray:
        """Horn torque (N m) of Present Current values through the linear model."""
        return self.current_to_amps(raw) * self.torque_constant

    # --- SI -> raw -------------------------------------------------------------------
    def rad_to_position(self, rad: Any) -> np.ndarray:
        """Nearest Goal Position value (int64) of a horn angle."""
        return np.rint(np.asarray(rad, dtype=np.float64) * (self.position_resolution / TWO_PI)
                       + self.position_center).astype(np.int64)

    def torque_to_current(self, torque: Any) -> np.ndarray:
        """Nearest Goal Current value (int64) of a horn torque, not yet clipped."""
        amps = np.asarray(torque, dtype=np.float64) / self.torque_constant
        return np.rint(amps / self.current_unit).astype(np.int64)


#: Built-in models. XM430-W350 is the project default (docs/design.md §8).
BUILTIN_MODELS: dict[str, ServoModel] = {m.name: m for m in (
    ServoModel('XM430-W350', model_number=1020, stall_torque=4.1, stall_current=2.3,
               current_limit_max=1193),
    ServoModel('XM430-W210', model_number=1030, stall_torque=3.0, stall_current=2.3,
               current_limit_max=1193),
    ServoModel('XM540-W270', model_number=1120, stall_torque=10.6, stall_current=4.4,
               current_limit_max=2047),
)}


def load_models(source: str | pathlib.Path | Mapping[str, Any] | None = None
                ) -> dict[str, ServoModel]:
    """The built-in table, extended or overridden by a YAML file or mapping.

    The YAML maps a model name to the :class:`ServoModel` fields, e.g.
    ``XM430-W350: {model_number: 1020, stall_torque: 4.1, stall_current: 2.3,
    current_limit_max: 1193}``.
    """
    models = dict(BUILTIN_MODELS)
    if source is None:
        return models
    if isinstance(source, Mapping):
        data = source
    else:
        path = pathlib.Path(source)
        try:
            data = yaml.safe_load(path.read_text())
        except (OSError, yaml.YAMLError) as exc:
            raise UnitsError(f'servo model file {path}: {exc}') from exc
    if not isinstance(data, Mapping):
        raise UnitsError('servo model table must be a mapping of name -> fields')
    fields = {f.name for f in dataclasses.fields(ServoModel)} - {'name'}
    for name, spec in data.items():
        if not isinstance(spec, Mapping):
            raise UnitsError(f'servo model {name}: expected a mapping of fields')
        unknown = set(spec) - fields
        if unknown:
            raise UnitsError(f'servo model {name}: unknown fields {sorted(unknown)}')
        try:
            models[str(name)] = ServoModel(name=str(name), **spec)
        except TypeError as exc:
            raise UnitsError(f'servo model {name}: {exc}') from exc
    return models


def get_model(name: str, models: Mapping[str, ServoModel] | None = None) -> ServoModel:
    """Look a model up by name, naming the known ones when it is missing."""
    table = BUILTIN_MODELS if models is None else models
    try:
        return table[name]
    except KeyError:
        raise UnitsError(f'unknown servo model {name!r}; known: {sorted(table)}') from None
