"""Plant parameters: the single source of truth, in SI units.

Every default names where it comes from: the paper's Table 2 (White and Xu, CMU-RI-TR-92-09), a value the
paper states in its text, or a calibration in this project (and what it was calibrated to match).
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np

__all__ = [
    "GRAVITY_PRESETS",
    "MAX_CABLE_STRAIN",
    "STABILITY_MARGIN",
    "PlantParams",
    "Randomization",
    "resolve_gravity",
]

#: Named target gravities, m/s^2.
GRAVITY_PRESETS: dict[str, float] = {"zero": 0.0, "weightless": 0.0, "lunar": 1.62, "moon": 1.62, "mars": 3.71}

CableModel = Literal["elastic", "rigid"]

#: largest cable strain allowed at the heaviest weight plus full motor torque (the linear-elastic model's range)
MAX_CABLE_STRAIN = 0.1
#: ``w^2 h (h + 2 loss_time)`` allowed for the fastest cable mode (4 is the integrator's stability limit)
STABILITY_MARGIN = 2.0


def resolve_gravity(target_gravity: float | str) -> float:
    """Return a target gravity in m/s^2 from a number or a preset name (``"lunar"``, ``"mars"``, ...)."""
    if isinstance(target_gravity, str):
        key = target_gravity.lower()
        if key not in GRAVITY_PRESETS:
            raise ValueError(f"target_gravity={target_gravity!r} is not a known preset; known: {sorted(GRAVITY_PRESETS)}")
        return GRAVITY_PRESETS[key]
    if isinstance(target_gravity, bool) or not isinstance(target_gravity, (int, float, np.integer, np.floating)):
        raise ValueError(
            f"target_gravity={target_gravity!r} must be a number in [0, 9) m/s^2 or a preset {sorted(GRAVITY_PRESETS)}"
        )
    value = float(target_gravity)
    if not (math.isfinite(value) and 0.0 <= value < 9.0):
        raise ValueError(f"target_gravity={target_gravity!r} must be a finite number in [0, 9) m/s^2")
    return value


def _range(lo: float, hi: float, *, lo_open: bool = False, hi_open: bool = False, note: str = "") -> dict:
    return {"lo": lo, "hi": hi, "lo_open": lo_open, "hi_open": hi_open, "note": note}


def _check_fields(cls: type, value: Mapping[str, Any], name: str) -> None:
    """A mapping that stands for a ``cls`` (JSON env kwargs) may hold only its fields."""
    unknown = sorted(set(value) - set(cls.__dataclass_fields__))
    if unknown:
        raise ValueError(f"{name} has unknown field(s) {unknown}; known: {list(cls.__dataclass_fields__)}")


@dataclass(frozen=True)
class PlantParams:
    """Physical parameters of the cable / pulley / counterweight rig and its electronics (SI units).

    Defaults reproduce the paper's experimental rig: Table 2 for the bodies, motor and strain gauge; the text for the
    loop rate (230 Hz), the cable modes (about 18 Hz and 28 Hz, lightly damped) and the friction (Coulomb about half of
    breakaway; a 0.286 N step does not move the uncontrolled payload, a 1.03 N step does).
    """

    # --- bodies (Table 2) ---
    payload_mass: float = field(default=0.2615, metadata={"unit": "kg", "src": "Table 2, m1", **_range(0, 50, lo_open=True)})
    counterweight_mass: float = field(
        default=0.3272, metadata={"unit": "kg", "src": "Table 2, m2", **_range(0, 50, lo_open=True)}
    )
    pulley_inertia: float = field(default=65e-6, metadata={"unit": "kg m^2", "src": "Table 2, J", **_range(0, 1, lo_open=True)})
    pulley_damping: float = field(default=6.5e-6, metadata={"unit": "N m s/rad", "src": "Table 2, D", **_range(0, 1)})
    pulley_radius: float = field(default=0.0095, metadata={"unit": "m", "src": "Table 2, R", **_range(0, 1, lo_open=True)})
    gravity: float = field(default=9.81, metadata={"unit": "m/s^2", "src": "Earth", **_range(0, 30, lo_open=True)})

    # --- friction on the pulley (section V, Tustin's model) ---
    static_friction: float = field(
        default=6.65e-3,
        metadata={"unit": "N m", "src": "calibrated: breakaway = 0.70 N at the payload (R * 0.70 N)", **_range(0, 1)},
    )
    coulomb_friction: float = field(
        default=3.3e-3,
        metadata={"unit": "N m", "src": "section V: about half the breakaway torque", **_range(0, 1)},
    )
    stribeck_velocity: float = field(
        default=0.1,
        metadata={"unit": "rad/s", "src": "calibrated: ~1 mm/s at the payload", **_range(0, 100, lo_open=True)},
    )

    # --- cable ---
    cable_model: CableModel = field(default="elastic", metadata={"unit": "", "src": "'elastic' or 'rigid' (Table 1)"})
    cable_axial_stiffness: float = field(
        default=12_000.0,
        metadata={"unit": "N", "src": "calibrated: EA giving modes of 18 Hz and 28 Hz at mid-stroke", **_range(10, 1e7)},
    )
    payload_cable_length: float = field(
        default=4.15,
        metadata={
            "unit": "m",
            "src": "calibrated: payload-side cable length at z = 0 (mid-stroke)",
            **_range(0, 100, lo_open=True),
        },
    )
    counterweight_cable_length: float = field(
        default=1.85,
        metadata={"unit": "m", "src": "calibrated: counterweight-side cable length at z = 0", **_range(0, 100, lo_open=True)},
    )
    cable_loss_time: float = field(
        default=5e-4,
        metadata={
            "unit": "s",
            "src": "calibrated: damping c = loss_time * EA / L; damping ratios ~3% and ~4% at mid-stroke",
            **_range(0, 0.1),
        },
    )

    # --- motor and torque servo (Table 2) ---
    torque_constant: float = field(
        default=52e-3, metadata={"unit": "N m/A", "src": "Table 2, K_T", **_range(0, 10, lo_open=True)}
    )
    servo_gain: float = field(
        default=1.482, metadata={"unit": "A/V", "src": "Table 2, servo gain", **_range(0, 100, lo_open=True)}
    )
    max_current: float = field(
        default=2.0,
        metadata={"unit": "A", "src": "assumed servo current limit: max torque 0.104 N m", **_range(0, 100, lo_open=True)},
    )
    motor_time_constant: float = field(
        default=1e-3,
        metadata={"unit": "s", "src": "assumed: electrical lag << mechanical (section II)", **_range(0, 0.1)},
    )
    servo_offset: float = field(
        default=0.0,
        metadata={"unit": "N m", "src": "torque-servo offset (section VI); zero on the nominal plant", **_range(-0.05, 0.05)},
    )

    # --- sensors ---
    gauge_gain: float = field(
        default=1.06, metadata={"unit": "V/N", "src": "Table 2, strain gauge", **_range(0, 100, lo_open=True)}
    )
    gauge_offset: float = field(default=0.438, metadata={"unit": "V", "src": "Table 2, strain gauge", **_range(-10, 10)})
    gauge_noise: float = field(
        default=2e-3, metadata={"unit": "V", "src": "assumed amplifier noise (std), ~0.4 LSB", **_range(0, 1)}
    )
    adc_bits: int = field(default=12, metadata={"unit": "bit", "src": "DT2801 12-bit A/D (section IV)", **_range(4, 24)})
    adc_range: float = field(
        default=10.0, metadata={"unit": "V", "src": "A/D input range +/-adc_range", **_range(0, 100, lo_open=True)}
    )
    encoder_counts: int = field(
        default=8000,
        metadata={"unit": "counts/rev", "src": "assumed 2000-line quadrature encoder (x4)", **_range(4, 10_000_000)},
    )

    sensing_delay: int = field(
        default=0,
        metadata={
            "unit": "samples",
            "src": "extra delay of the sensor readings (gauge, encoder) beyond the loop's one sample; 0 on the paper's "
            "rig (a robustness axis: a slower A/D or bus)",
            **_range(0, 10),
        },
    )

    # --- loop and simulation ---
    sample_rate: float = field(default=230.0, metadata={"unit": "Hz", "src": "section VII: 230 Hz loop", **_range(10, 10_000)})
    substeps: int = field(
        default=8,
        metadata={"unit": "", "src": "physics substeps per control period (0.54 ms at 230 Hz)", **_range(1, 1000)},
    )
    half_stroke: float = field(
        default=1.5,
        metadata={
            "unit": "m",
            "src": "vertical workspace +/- half_stroke around mid-stroke (end stops)",
            **_range(0, 50, lo_open=True),
        },
    )

    def __post_init__(self) -> None:
        for name, lo, hi, lo_open, hi_open, integer in _CHECKS:
            value = getattr(self, name)
            if name == "cable_model":
                if value not in ("elastic", "rigid"):
                    raise ValueError(f"cable_model={value!r} must be 'elastic' or 'rigid'")
                continue
            if integer:
                if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
                    raise ValueError(f"{name}={value!r} must be an integer in {_allowed(name)}")
            elif isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
                raise ValueError(f"{name}={value!r} must be a real number in {_allowed(name)}")
            v = float(value)
            ok = math.isfinite(v)
            ok = ok and (v > lo if lo_open else v >= lo)
            ok = ok and (v < hi if hi_open else v <= hi)
            if not ok:
                raise ValueError(f"{name}={value!r} is outside the allowed range {_allowed(name)}")
        if self.coulomb_friction > self.static_friction:
            raise ValueError(
                f"coulomb_friction={self.coulomb_friction!r} must not exceed static_friction={self.static_friction!r} N m"
            )
        if self.half_stroke >= self.payload_cable_length:
            raise ValueError(
                f"half_stroke={self.half_stroke!r} must be shorter than payload_cable_length={self.payload_cable_length!r} m"
            )
        if self.gauge_gain * 1.0 + self.gauge_offset >= self.adc_range:
            raise ValueError(f"adc_range={self.adc_range!r} V cannot hold the strain-gauge output at 1 N")
        self._check_physical_limits()

    def _check_physical_limits(self) -> None:
        """Cross-field limits that keep the simulation physical and its integrator stable for every command sequence.

        The integrator is explicit in the cable forces and the pulley's viscous damping; outside these limits it
        would blow up (or a cable would stretch beyond its linear-elastic range) instead of failing with a message.
        """
        h = self.sample_period / self.substeps
        rigid_inertia = self.pulley_inertia + self.pulley_radius**2 * (self.payload_mass + self.counterweight_mass)
        inertia = rigid_inertia if self.cable_model == "rigid" else self.pulley_inertia
        max_damping = inertia / h
        if self.pulley_damping > max_damping:
            raise ValueError(
                f"pulley_damping={self.pulley_damping!r} N m s/rad is beyond what the integrator handles with this pulley "
                f"and substep: allowed range [0, {max_damping:.4g}] (pulley_damping * h / inertia <= 1, h = {h:.3g} s)"
            )
        if self.cable_model == "rigid":
            return
        if self.half_stroke >= self.counterweight_cable_length:
            raise ValueError(
                f"half_stroke={self.half_stroke!r} must be shorter than "
                f"counterweight_cable_length={self.counterweight_cable_length!r} m (elastic cable)"
            )
        load = max(self.payload_mass, self.counterweight_mass) * self.gravity + self.max_torque / self.pulley_radius
        min_stiffness = load / MAX_CABLE_STRAIN
        if self.cable_axial_stiffness < min_stiffness:
            raise ValueError(
                f"cable_axial_stiffness={self.cable_axial_stiffness!r} N is too soft for a {load:.4g} N load (heaviest "
                f"weight plus full motor torque): allowed range [{min_stiffness:.4g}, 1e7] N "
                f"(strain <= {MAX_CABLE_STRAIN:g})"
            )
        need = self.min_substeps
        if self.substeps < need:
            f_max = self.fastest_mode_frequency
            if need > 1000:
                raise ValueError(
                    f"no substeps up to 1000 integrate this cable stably (fastest mode {f_max:.4g} Hz at the end of the "
                    f"stroke, cable_loss_time={self.cable_loss_time!r} s): lower cable_axial_stiffness or "
                    f"cable_loss_time, lengthen the cables or shorten half_stroke"
                )
            raise ValueError(
                f"substeps={self.substeps!r} is too few for this cable (fastest mode {f_max:.4g} Hz at the end of the "
                f"stroke, cable_loss_time={self.cable_loss_time!r} s): allowed range [{need}, 1000]"
            )

    # --- derived quantities (never stored twice) ---
    @property
    def sample_period(self) -> float:
        """Control period T, s."""
        return 1.0 / self.sample_rate

    @property
    def max_torque(self) -> float:
        """Motor torque at full command (|action| = 1), N m: K_T * max_current."""
        return self.torque_constant * self.max_current

    @property
    def torque_per_volt(self) -> float:
        """Torque per servo input volt, N m/V (the 77e-3 of the paper's C(z))."""
        return self.torque_constant * self.servo_gain

    @property
    def effective_mass(self) -> float:
        """M = m1 + m2 + J/R^2, kg: the apparent mass of the passive system."""
        return self.payload_mass + self.counterweight_mass + self.pulley_inertia / self.pulley_radius**2

    @property
    def imbalance_torque(self) -> float:
        """Motor torque holding the two masses at rest, N m: R g (m1 - m2) (negative: the counterweight is heavier)."""
        return self.pulley_radius * self.gravity * (self.payload_mass - self.counterweight_mass)

    @property
    def fastest_mode_frequency(self) -> float:
        """Highest undamped cable-mode frequency over the stroke, Hz (0 for the rigid cable).

        Evaluated with both segments at their shortest (``L1_0 - half_stroke``, ``L2_0 - half_stroke``): a bound on
        the stiffest configuration the payload can reach, which is what the integrator's stability depends on.
        """
        if self.cable_model == "rigid":
            return 0.0
        k1 = self.cable_axial_stiffness / (self.payload_cable_length - self.half_stroke)
        k2 = self.cable_axial_stiffness / max(self.counterweight_cable_length - self.half_stroke, 1e-9)
        m1, mp, m2 = self.payload_mass, self.pulley_inertia / self.pulley_radius**2, self.counterweight_mass
        # The chain payload - k1 - pulley - k2 - counterweight: M^-1/2 K M^-1/2 has the rigid mode (eigenvalue 0),
        # so its other two eigenvalues solve w^4 - trace w^2 + (sum of the principal 2x2 minors) = 0.
        trace = k1 / m1 + (k1 + k2) / mp + k2 / m2
        minors = k1 * k2 * (1.0 / (m1 * mp) + 1.0 / (m1 * m2) + 1.0 / (mp * m2))
        omega2 = 0.5 * (trace + math.sqrt(max(trace * trace - 4.0 * minors, 0.0)))
        return math.sqrt(omega2) / (2.0 * math.pi)

    @property
    def min_substeps(self) -> int:
        """Fewest substeps per control period that integrate the cable stably (1 for the rigid cable).

        Symplectic Euler on a mode of angular frequency w with the cable's stiffness-proportional damping
        (loss time tau) is stable for ``w^2 h (h + 2 tau) < 4``; we keep a factor 2 of margin
        (``<= STABILITY_MARGIN``) for the cable's geometric nonlinearity and the pulley's friction.
        """
        if self.cable_model == "rigid":
            return 1
        w2 = (2.0 * math.pi * self.fastest_mode_frequency) ** 2
        tau = self.cable_loss_time
        h_max = -tau + math.sqrt(tau * tau + STABILITY_MARGIN / w2)
        return max(1, math.ceil(self.sample_period / h_max * (1.0 - 1e-12)))

    @property
    def encoder_resolution(self) -> float:
        """Encoder angle per count, rad."""
        return 2.0 * math.pi / self.encoder_counts

    @property
    def adc_lsb(self) -> float:
        """A/D quantisation step, V."""
        return 2.0 * self.adc_range / 2**self.adc_bits

    def replace(self, **changes: object) -> PlantParams:
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)

    def to_json(self) -> str:
        """Every field as a JSON object (field order, SI units as in the class), the text ``from_json`` reads back
        to an equal ``PlantParams``: floats are written with ``repr``'s shortest round-trip digits."""
        return json.dumps({f.name: getattr(self, f.name) for f in dataclasses.fields(self)}, indent=2) + "\n"

    @classmethod
    def from_json(cls, text: str, name: str = "params") -> PlantParams:
        """The ``PlantParams`` of a JSON object of its fields (``to_json``'s text; fields left out keep their
        defaults, an unknown field is an error).  ``name``: what the text is, for errors."""
        try:
            value = json.loads(text)
        except json.JSONDecodeError as err:
            raise ValueError(f"{name} is not valid JSON: {err}") from None
        if not isinstance(value, dict):
            raise ValueError(f"{name} must hold a JSON object of PlantParams fields, got {type(value).__name__}")
        coerced = cls.coerce(value, name)
        assert coerced is not None
        return coerced

    @classmethod
    def coerce(
        cls, value: PlantParams | Mapping[str, Any] | str | os.PathLike | None, name: str = "params"
    ) -> PlantParams | None:
        """``value`` itself, None, the defaults with the fields of a mapping changed (the form JSON env kwargs
        and ``env.spec.to_json()`` give: ``{"static_friction": 0.008}``), or the path of a JSON file of them
        (``"rig.json"``, as ``python -m gc_env.identify fit`` writes it).  ``name``: the argument, for errors."""
        if value is None or isinstance(value, cls):
            return value
        if isinstance(value, (str, os.PathLike)):
            path = Path(value)
            try:
                text = path.read_text()
            except OSError as err:
                reason = err.strerror or str(err)
                raise ValueError(f"{name}={str(value)!r}: cannot read the PlantParams JSON file ({reason})") from None
            return cls.from_json(text, f"{name}={str(value)!r}")
        if isinstance(value, Mapping):
            _check_fields(cls, value, name)
            try:
                return cls(**value)
            except ValueError as err:
                raise ValueError(f"{name}: {err}") from None
        raise ValueError(
            f"{name}={value!r} must be a gc_env.PlantParams, a mapping of its fields or None (or the path of a JSON file of them)"
        )

    @classmethod
    def describe(cls) -> list[tuple[str, object, str, str]]:
        """(field, default, unit, source) for every field: the table in the README is made from this."""
        return [(f.name, f.default, f.metadata.get("unit", ""), f.metadata.get("src", "")) for f in dataclasses.fields(cls)]


def _field_checks() -> tuple[tuple[str, float, float, bool, bool, bool], ...]:
    """(name, lo, hi, lo_open, hi_open, integer) of every PlantParams field, from the field metadata."""
    out = []
    for f in dataclasses.fields(PlantParams):
        m = f.metadata
        if f.name == "cable_model":
            out.append((f.name, 0.0, 0.0, False, False, False))
        else:
            integer = f.type == "int" or isinstance(f.default, int)
            out.append((f.name, m["lo"], m["hi"], m["lo_open"], m["hi_open"], integer))
    return tuple(out)


#: read once: validation runs at every randomised reset
_CHECKS = _field_checks()


def _allowed(name: str) -> str:
    """A field's allowed range as the error messages spell it: ``(0, 50] m``."""
    m = PlantParams.__dataclass_fields__[name].metadata
    lb = "(" if m["lo_open"] else "["
    rb = ")" if m["hi_open"] else "]"
    return f"{lb}{m['lo']}, {m['hi']}{rb} {m['unit']}".rstrip()


@dataclass(frozen=True)
class Randomization:
    """Ranges of the per-episode domain randomisation (``randomize=True``); each a multiplicative factor
    ``(lo, hi)`` drawn uniformly, except ``servo_offset`` (N m, additive)."""

    friction: tuple[float, float] = (0.5, 1.6)
    """scales static and Coulomb friction together"""
    coulomb_ratio: tuple[float, float] = (0.85, 1.15)
    """scales Coulomb friction alone (kept <= breakaway)"""
    stribeck_velocity: tuple[float, float] = (0.5, 2.0)
    payload_mass: tuple[float, float] = (0.85, 1.15)
    counterweight_mass: tuple[float, float] = (0.97, 1.05)
    pulley_damping: tuple[float, float] = (0.5, 2.0)
    cable_axial_stiffness: tuple[float, float] = (0.7, 1.3)
    cable_loss_time: tuple[float, float] = (0.5, 2.0)
    gauge_noise: tuple[float, float] = (0.5, 2.0)
    servo_offset: tuple[float, float] = (-1e-3, 1e-3)

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if not (isinstance(value, tuple) and len(value) == 2 and all(_is_real(v) for v in value)):
                raise ValueError(f"Randomization.{f.name}={value!r} must be a pair of numbers (lo, hi)")
            lo, hi = value
            if not (math.isfinite(lo) and math.isfinite(hi) and lo <= hi):
                raise ValueError(f"Randomization.{f.name}=({lo!r}, {hi!r}) must be a finite range with lo <= hi")
            if f.name != "servo_offset" and lo <= 0:
                raise ValueError(f"Randomization.{f.name}=({lo!r}, {hi!r}) must be positive factors")

    @classmethod
    def coerce(cls, value: Randomization | Mapping[str, Any] | None) -> Randomization | None:
        """``value`` itself, None, or the default ranges with those of a mapping changed (the JSON form:
        ``{"friction": [0.5, 2.0]}``; lists become the ``(lo, hi)`` tuples)."""
        if value is None or isinstance(value, cls):
            return value
        if isinstance(value, Mapping):
            _check_fields(cls, value, "randomization")
            return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in value.items()})
        raise ValueError(f"randomization={value!r} must be a gc_env.Randomization, a mapping of its fields or None")

    def sample(self, nominal: PlantParams, rng: np.random.Generator) -> PlantParams:
        """Draw one plant around ``nominal``."""
        names = _SAMPLED
        bounds = np.array([getattr(self, name) for name in names])
        # one vector draw: the same numbers as one rng.uniform(lo, hi) per field, in this order
        u = dict(zip(names, rng.uniform(bounds[:, 0], bounds[:, 1]).tolist(), strict=True))
        friction = u["friction"]
        static = nominal.static_friction * friction
        coulomb = min(nominal.coulomb_friction * friction * u["coulomb_ratio"], static)
        return nominal.replace(
            static_friction=static,
            coulomb_friction=coulomb,
            stribeck_velocity=nominal.stribeck_velocity * u["stribeck_velocity"],
            payload_mass=nominal.payload_mass * u["payload_mass"],
            counterweight_mass=nominal.counterweight_mass * u["counterweight_mass"],
            pulley_damping=nominal.pulley_damping * u["pulley_damping"],
            cable_axial_stiffness=nominal.cable_axial_stiffness * u["cable_axial_stiffness"],
            cable_loss_time=nominal.cable_loss_time * u["cable_loss_time"],
            gauge_noise=nominal.gauge_noise * u["gauge_noise"],
            servo_offset=min(max(nominal.servo_offset + u["servo_offset"], -0.05), 0.05),
        )


def _is_real(v: object) -> bool:
    return not isinstance(v, bool) and isinstance(v, (int, float, np.integer, np.floating))


#: the Randomization fields in the order sample() draws them
_SAMPLED = (
    "friction", "coulomb_ratio", "stribeck_velocity", "payload_mass", "counterweight_mass", "pulley_damping",
    "cable_axial_stiffness", "cable_loss_time", "gauge_noise", "servo_offset",
)  # fmt: skip
