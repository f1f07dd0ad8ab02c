"""The paper's three-pinion mechanism (``mechanism.kind: three_pinion``), derived from a configuration.

Symbols follow the paper and ``shared/MODEL.md``: radii R1, R2, R3 [m],
inertias I1, I2, I3 [kg m^2], rack mass m [kg], mesh stiffness k_ij(roll) [N/m],
damping c_ij [N s/m], backlash b_ij [m], preload delta_ij [m]. Meshes are
ordered 12, 13, 24, 34 everywhere. The conventional kinds beside it are in
:mod:`antibacklash_ros.model.mechanisms`; :class:`Mechanism` has the same members
(:class:`~antibacklash_ros.model.mechanisms.base.MechanismModel`).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, ClassVar

import numpy as np

from antibacklash_ros.config.choices import (
    LoadMode,  # re-exported: the load modes are defined once, in the configuration's choices
    MechanismKind,
    PreloadBalance,
    StiffnessModelKind,
    parse_choice,
)
from antibacklash_ros.config.fields import ConfigError
from antibacklash_ros.model.errors import gap_error_samples
from antibacklash_ros.model.mechanisms.base import Input, InputChannel, csv_columns, efforts_by_joint
from antibacklash_ros.model.stiffness import (
    ConstantStiffness,
    PeriodicSpline,
    TableStiffness,
    WaveStiffness,
)
from antibacklash_ros.model.system import Coulomb, ElementKind, System

if TYPE_CHECKING:
    from collections.abc import Mapping, Sequence

    from antibacklash_ros.config.schema import Config, MeshStiffnessConfig
    from antibacklash_ros.model.stiffness import StiffnessModel


MESHES = ('12', '13', '24', '34')
"""Mesh names in the order used by every array."""

JOINT_NAMES = ('pinion1_joint', 'pinion2_joint', 'pinion3_joint', 'rack_joint')
"""Joints (bodies) in the order of the state vector: the one definition that the node's
``joint_states``, the URDF, the effort commands and the bag tools use."""

MESH_NAMES = tuple(f'mesh_{m}' for m in MESHES)
"""Entries of ``mesh_states`` and ``contact``, in the model's mesh order."""

COORDINATE_NAMES = ('theta1', 'theta2', 'theta3', 'x')
"""Symbols of the body coordinates (CSV columns)."""

MESH_SYMBOLS = tuple(f'x{m}' for m in MESHES)
"""Symbols of the mesh coordinates of Eq. 1 (CSV columns)."""


def disc_inertia(mass: float, outer_radius: float, bore_radius: float) -> float:
    """Polar moment of inertia of a hollow disc, I = m (r_o^2 + r_i^2) / 2 [kg m^2].

    The pinions' inertias are not given by the paper. A pinion is taken as a disc
    of its pitch radius (the teeth above the pitch circle roughly fill the gaps
    below it) with its bore, carrying the mass of Table 1.

    >>> round(disc_inertia(0.222, 0.024, 0.0) * 1e5, 4)
    6.3936
    """
    return 0.5 * mass * (outer_radius**2 + bore_radius**2)


def stiffness_model(mesh: MeshStiffnessConfig, config: Config, rack: bool) -> StiffnessModel:
    """Build the stiffness model that a mesh's configuration names.

    Raises:
        ConfigError: For a model name the schema does not know (never a silent default).
    """
    pinion = config.pinion
    kind = parse_choice(StiffnessModelKind, f'stiffness.{"rack_pinion" if rack else "pinion_pinion"}.model',
                        mesh.model)
    if kind is StiffnessModelKind.CONSTANT:
        return ConstantStiffness(mesh.mean)
    if kind is StiffnessModelKind.WAVE:
        return WaveStiffness(mesh.mean, mesh.ratio, mesh.contact_ratio, mesh.transition)
    if kind is StiffnessModelKind.TABLE:
        return TableStiffness.from_csv(mesh.table_file, mesh.table_abscissa, pinion.teeth)
    if kind is StiffnessModelKind.FE:
        from antibacklash_ros.model.geometry_adapter import fe_stiffness

        return fe_stiffness(config, rack, smoothing=mesh.transition)
    if kind is StiffnessModelKind.GEOMETRY:
        from antibacklash_ros.model.geometry_adapter import geometry_stiffness

        return geometry_stiffness(config, rack, smoothing=mesh.transition)
    raise ValueError(f'stiffness model {kind.value!r}: not implemented')


def mesh_spline(mesh: MeshStiffnessConfig, config: Config, rack: bool) -> PeriodicSpline:
    """The stiffness of a mesh kind over one mesh cycle, as the integrators evaluate it.

    Smoothed switches get at least 8 samples across their width; a wave with ``transition`` 0
    and a table with ``table_interpolation`` other than cubic keep their exact breaks.
    """
    model = stiffness_model(mesh, config, rack)
    samples = mesh.samples
    if StiffnessModelKind(mesh.model) in (StiffnessModelKind.WAVE, StiffnessModelKind.GEOMETRY,
                                         StiffnessModelKind.FE) \
            and mesh.transition > 0:
        samples = max(samples, math.ceil(8.0 / mesh.transition))
    if isinstance(model, WaveStiffness):
        return model.spline(samples)
    if isinstance(model, TableStiffness):
        spline = model.spline(samples, mesh.table_interpolation)
        model.check_interpolation(spline, f'stiffness.{"rack_pinion" if rack else "pinion_pinion"}.table_file '
                                          f'{mesh.table_file}')
        return spline
    return PeriodicSpline.from_samples(model.sample(samples))


@dataclass(frozen=True)
class Mechanism:
    """Everything the equations of motion need, in SI units.

    Attributes:
        radii: R1, R2, R3 [m].
        inertias: I1, I2, I3 [kg m^2].
        rack_mass: m [kg].
        teeth: Teeth of pinions 1, 2, 3.
        splines: Stiffness of meshes 12, 13, 24, 34 over a mesh cycle.
        phases: Phase of each mesh's stiffness, fraction of a cycle.
        mean_stiffness: Mean stiffness of each mesh [N/m].
        damping: Damping coefficient c of each mesh [N s/m].
        backlash: Backlash b of each mesh [m].
        damping_when_separated: Damping acts in the dead zone too (Eq. 3).
        preload_ratio: delta2 / delta1.
        load_mode: How the rack force is computed.
        viscous: External load: viscous friction [N s/m].
        coulomb: External load: Coulomb friction [N].
        coulomb_velocity: External load: smoothing speed of Coulomb friction [m/s].
        travel_limits: End stops are modelled.
        travel: Lower and upper end of travel [m].
        stop_stiffness: End-stop stiffness [N/m].
        stop_damping: End-stop damping [N s/m].
    """

    radii: tuple[float, float, float]
    inertias: tuple[float, float, float]
    rack_mass: float
    teeth: tuple[int, int, int]
    splines: tuple[PeriodicSpline, PeriodicSpline, PeriodicSpline, PeriodicSpline]
    phases: tuple[float, float, float, float]
    mean_stiffness: tuple[float, float, float, float]
    damping: tuple[float, float, float, float]
    backlash: tuple[float, float, float, float]
    damping_when_separated: bool
    preload_ratio: float
    load_mode: LoadMode
    viscous: float
    coulomb: float
    coulomb_velocity: float
    travel_limits: bool
    travel: tuple[float, float]
    stop_stiffness: float
    stop_damping: float
    gap_error: np.ndarray | None = None
    """Gap errors e_ij [m] of the meshes over one revolution, (4, Z n) at rolls j / n
    (:func:`antibacklash_ros.model.errors.gap_error_samples`), or None."""

    @classmethod
    def from_config(cls, config: Config) -> Mechanism:
        """Derive the mechanism from a validated configuration.

        Damping: ``c = 2 zeta sqrt(k_mean m_eq)`` with the equivalent mass of the
        mesh along its line of action, ``m_eq = 1 / (R_i^2/I_i + R_j^2/I_j)`` for
        two pinions and ``1 / (R^2/I + 1/m)`` for a pinion and the rack.
        Preload: ``delta2 = delta1 k12 / k24`` (force balance, MODEL.md) or the
        paper's printed ``delta1 k24 / k12``.

        Raises:
            ConfigError: For a configuration of another ``mechanism.kind`` (build it with
                :func:`~antibacklash_ros.model.mechanisms.registry.build_mechanism`), or an
                unknown choice.
        """
        kind = parse_choice(MechanismKind, 'mechanism.kind', config.mechanism.kind)
        if kind is not MechanismKind.THREE_PINION:
            raise ConfigError(f"mechanism.kind = '{kind.value}': this is the three_pinion model (the paper's); "
                              'build the others with model.mechanisms.registry.build_mechanism')
        pin = config.pinion
        radius = pin.pitch_radius
        inertia = pin.inertia or disc_inertia(pin.mass, radius, 0.5 * pin.bore_diameter)
        kinds = (config.stiffness.pinion_pinion, config.stiffness.rack_pinion)
        pp, rp = (mesh_spline(kinds[i], config, rack=bool(i)) for i in (0, 1))
        k_pp, k_rp = pp.mean, rp.mean
        m_pp = 1.0 / (2.0 * radius**2 / inertia)
        m_rp = 1.0 / (radius**2 / inertia + 1.0 / config.rack.mass)
        c_pp = 2.0 * config.damping.pinion_pinion_ratio * math.sqrt(k_pp * m_pp)
        c_rp = 2.0 * config.damping.rack_pinion_ratio * math.sqrt(k_rp * m_rp)
        balance = parse_choice(PreloadBalance, 'preload.balance', config.preload.balance)
        ratio = k_pp / k_rp if balance is PreloadBalance.FORCE else k_rp / k_pp
        load = config.load
        travel = config.travel
        return cls(
            radii=(radius, radius, radius),
            inertias=(inertia, inertia, inertia),
            rack_mass=config.rack.mass,
            teeth=(pin.teeth, pin.teeth, pin.teeth),
            splines=(pp, pp, rp, rp),
            phases=config.stiffness.phases,
            mean_stiffness=(k_pp, k_pp, k_rp, k_rp),
            damping=(c_pp, c_pp, c_rp, c_rp),
            backlash=(config.backlash.pinion_pinion,) * 2 + (config.backlash.rack_pinion,) * 2,
            damping_when_separated=config.damping.when_separated,
            preload_ratio=ratio,
            load_mode=parse_choice(LoadMode, 'load.mode', load.mode),
            viscous=load.viscous,
            coulomb=load.coulomb,
            coulomb_velocity=load.coulomb_velocity,
            travel_limits=travel.limits,
            travel=(travel.minimum, travel.maximum),
            stop_stiffness=travel.stop_stiffness,
            stop_damping=travel.stop_damping,
            gap_error=gap_error_samples(config),
        )

    kind: ClassVar[MechanismKind] = MechanismKind.THREE_PINION
    joint_names: ClassVar[tuple[str, ...]] = JOINT_NAMES
    """Names of the bodies' joints, in the order of the state vector."""
    mesh_names: ClassVar[tuple[str, ...]] = MESH_NAMES
    """Names of the meshes, in the order of every per-mesh array."""
    coordinate_names: ClassVar[tuple[str, ...]] = COORDINATE_NAMES
    mesh_symbols: ClassVar[tuple[str, ...]] = MESH_SYMBOLS
    te_definition: ClassVar[str] = 'x - R1 theta1'
    """Eq. 6."""
    PRELOAD: ClassVar[InputChannel] = InputChannel(
        Input.DELTA1, 'm', 'preload delta1 of meshes 12, 13 (delta2 follows)', 'preload.delta1')
    """The screw preload delta1 [m]."""

    @property
    def csv_columns(self) -> tuple[str, ...]:
        """CSV columns of a trajectory: t, theta1..3, x, x12..x34, te (s, rad, m)."""
        return csv_columns(self)

    @property
    def drive_radius(self) -> float:
        """R1 [m]: pinion 1 is driven."""
        return self.radii[0]

    @property
    def channels(self) -> tuple[InputChannel, ...]:
        """Torque on pinion 1, the screw preload delta1, and the rack force of an external load."""
        out = [InputChannel(Input.TORQUE, 'N*m', 'torque T on pinion 1', 'input.torque', JOINT_NAMES[0]),
               self.PRELOAD]
        if self.load_mode is LoadMode.EXTERNAL:
            out.append(InputChannel(Input.RACK_FORCE, 'N', 'external rack force', 'load.force', JOINT_NAMES[3]))
        return tuple(out)

    @property
    def actuated_joints(self) -> tuple[str, ...]:
        """Pinion 1 (torque) and the rack (external force); pinions 2 and 3 are idlers."""
        return (JOINT_NAMES[0], JOINT_NAMES[3])

    @property
    def preload(self) -> InputChannel:
        """The screw preload delta1 [m]."""
        return self.PRELOAD

    @property
    def initial_commands(self) -> dict[str, float]:
        """None beyond the simulator's torque, preload and rack force."""
        return {}

    def scheduled_inputs(self, torque: np.ndarray, commands: Mapping[str, float]) -> dict[str, np.ndarray]:
        """No input follows the torque by a schedule."""
        return {}

    def rest_deflection(self, commands: Mapping[str, float]) -> None:
        """None: with the force-balance preload the rest state is undeflected (q = n r)."""
        return None

    def commands_from_efforts(self, efforts: Mapping[str, float]) -> dict[str, float]:
        """``pinion1_joint`` effort -> torque, ``rack_joint`` effort -> rack force (idlers ignored)."""
        found = efforts_by_joint(efforts, JOINT_NAMES, self.actuated_joints)
        names = {JOINT_NAMES[0]: Input.TORQUE.value, JOINT_NAMES[3]: Input.RACK_FORCE.value}
        return {names[j]: v for j, v in found.items()}

    def static_required_preload(self, torques: Sequence[float] | np.ndarray) -> float:
        """Static minimum delta1 [m] over these torques (closed form, :mod:`.preload_static`)."""
        from antibacklash_ros.model.preload_static import static_min_preload

        t = np.abs(np.asarray(torques, dtype=float))
        return static_min_preload(self, float(t.max(initial=0.0)))

    @functools.cached_property
    def mass_matrix(self) -> np.ndarray:
        """M = diag(I1, I2, I3, m)."""
        return np.diag([*self.inertias, self.rack_mass])

    @functools.cached_property
    def projection(self) -> np.ndarray:
        """P of Eq. 2: mesh coordinates {x12, x13, x24, x34} = P {theta1, theta2, theta3, x}."""
        r1, r2, r3 = self.radii
        return np.array(
            [
                [-r1, r2, 0.0, 0.0],  # Eq. 1a
                [r1, 0.0, -r3, 0.0],  # Eq. 1b
                [0.0, -r2, 0.0, 1.0],  # Eq. 1c
                [0.0, 0.0, r3, -1.0],  # Eq. 1d
            ]
        )

    @functools.cached_property
    def system(self) -> System:
        """The equations of motion as data for the integrator and the reference (model/system.py).

        Bodies pinion 1..3 and the rack; elements the meshes 12, 13, 24, 34 (Eq. 1, 5) and,
        with travel limits, the upper and lower end stops (one-sided springs with damping
        while in contact). Inputs: the torque T on pinion 1 (with the paper's rack force
        -T/R1 in the constant-speed case), the external rack force and the friction force
        (external load), the preload delta1 and the constant 1 (end-stop positions, back
        flanks).
        """
        r1 = self.radii[0]
        external = self.load_mode == LoadMode.EXTERNAL
        coulomb = external and self.coulomb > 0
        names_w = ['torque'] + (['rack_force'] if external else []) + (['friction'] if coulomb else [])
        g = np.zeros((4, len(names_w)))
        g[0, 0] = 1.0
        if external:
            g[3, 1] = 1.0
            if coulomb:
                g[3, 2] = 1.0
        else:
            g[3, 0] = -1.0 / r1  # the paper's constant-speed case: F_rack = -T / R1
        rows = [list(r) for r in self.projection]
        names = list(MESH_NAMES)
        kind = [ElementKind.MESH] * 4
        splines = [self.splines[0], self.splines[2]]
        spline_of = [0, 0, 1, 1]
        if any(self.splines[i] is not self.splines[2 * (i // 2)] for i in range(4)):
            splines = list(self.splines)
            spline_of = [0, 1, 2, 3]
        phase = list(self.phases)
        damping = list(self.damping)
        backlash = list(self.backlash)
        damp_sep = [self.damping_when_separated] * 4
        d = [[1.0, 0.0], [1.0, 0.0], [self.preload_ratio, 0.0], [self.preload_ratio, 0.0]]
        if self.travel_limits:
            stop = PeriodicSpline.from_samples(np.array([self.stop_stiffness]))
            splines.append(stop)
            for name, sign, position in (('stop_upper', 1.0, self.travel[1]), ('stop_lower', -1.0, self.travel[0])):
                rows.append([0.0, 0.0, 0.0, sign])
                names.append(name)
                kind.append(ElementKind.STOP)
                spline_of.append(len(splines) - 1)
                phase.append(0.0)
                damping.append(self.stop_damping)
                backlash.append(math.inf)
                damp_sep.append(False)
                d.append([0.0, -sign * position])  # z = sign (x - position) > 0 on the stop
        body_damping = np.zeros((4, 4))
        if external:
            body_damping[3, 3] = self.viscous
        offset_names = ['delta1', 'one']
        gap_errors: tuple = ()
        if self.gap_error is not None:
            # one offset input per element, filled by the integrator with e_ij at the mid roll
            d = [row + [1.0 if k == e else 0.0 for k in range(len(d))] for e, row in enumerate(d)]
            offset_names += [f'gap_error_{e}' for e in range(len(names))]
            gap_errors = tuple(PeriodicSpline.from_samples(self.gap_error[e]) if e < 4 else None
                               for e in range(len(names)))
        return System(
            body_names=JOINT_NAMES,
            mass=np.array([*self.inertias, self.rack_mass]),
            element_names=tuple(names),
            kind=np.array(kind, dtype=np.int64),
            projection=np.array(rows),
            splines=tuple(splines),
            spline_of=np.array(spline_of, dtype=np.int64),
            phase=np.array(phase),
            damping=np.array(damping),
            backlash=np.array(backlash),
            damping_when_separated=np.array(damp_sep),
            body_damping=body_damping,
            force_inputs=g,
            offset_inputs=np.array(d),
            force_input_names=tuple(names_w),
            offset_input_names=tuple(offset_names),
            rigid_mode=np.array([1.0 / self.radii[0], 1.0 / self.radii[1], 1.0 / self.radii[2], 1.0]),
            pitch=self.circular_pitch,
            invariant_speed=not external and not self.travel_limits,  # end stops accelerate the rigid body
            coulomb=Coulomb(body=3, force=self.coulomb, velocity=self.coulomb_velocity, input=2)
            if coulomb else None,
            transmission_error=np.array([-r1, 0.0, 0.0, 1.0]),  # Eq. 6: TE = x - R1 theta1
            gap_errors=gap_errors,
            gap_error_cycles=self.teeth[0],
        )

    def preloads(self, delta1: float) -> np.ndarray:
        """delta_12, delta_13, delta_24, delta_34 for a preload delta1 [m]."""
        delta2 = delta1 * self.preload_ratio
        return np.array([delta1, delta1, delta2, delta2])

    @functools.cached_property
    def circular_pitch(self) -> float:
        """Circular pitch p = 2 pi R1 / Z1 [m]: rack travel of one mesh cycle."""
        return 2.0 * math.pi * self.radii[0] / self.teeth[0]

    @functools.cached_property
    def rigid_weights(self) -> np.ndarray:
        """Weights w with r = w . q, the rigid-body coordinate [m of rack travel].

        r is the mass-weighted mean position of the four bodies, expressed as rack
        travel: ``r = (sum I_i theta_i / R_i + m x) / (sum I_i / R_i^2 + m)``. It is
        decoupled from the meshes (P n = 0 for the rigid mode n) and equals
        ``R1 theta1 = R2 theta2 = R3 theta3 = x`` in rigid motion.
        """
        i, r = np.array(self.inertias), np.array(self.radii)
        w = np.array([*(i / r), self.rack_mass])
        return w / (np.sum(i / r**2) + self.rack_mass)

    def mesh_fraction(self, q: np.ndarray) -> np.ndarray:
        """Mesh-cycle fraction u = r / p (unwrapped) at positions q (..., 4)."""
        return np.asarray(q, dtype=float) @ self.rigid_weights / self.circular_pitch

    def stiffness_at(self, q: np.ndarray) -> np.ndarray:
        """Stiffness of each mesh [N/m] at positions q.

        All four meshes roll with the rigid-body coordinate r (see
        :attr:`rigid_weights`), each with its phase: ``k_ij(r / p + phase_ij)``.
        This departs from a per-pinion roll angle by the mesh deflection over the
        pitch, about 1e-4 of a cycle (MODEL.md), and keeps the roll of every mesh
        on one clock, which the exponential integrator relies on.

        Args:
            q: Array (..., 4) of theta1, theta2, theta3 [rad], x [m].

        Returns:
            Array (..., 4): k12, k13, k24, k34.
        """
        u = self.mesh_fraction(q)
        return np.stack([self.splines[i](u + self.phases[i]) for i in range(4)], axis=-1)
