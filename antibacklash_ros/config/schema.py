"""The one configuration schema of the twin: command line, node and bag replay.

Every value is in SI units (REP 103): metres, kilograms, seconds, radians,
newtons. Defaults are the paper's case study (Table 1 and its text, see
``shared/MODEL.md``); where the paper is silent the default says so in its
description.

The same file is read by the command line (``--config``) and passed to the
node as a ROS 2 parameter file (``--params-file``): the sections below are
nested under ``/**: ros__parameters:`` and become dotted parameter names such
as ``stiffness.pinion_pinion.mean``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from antibacklash_ros.config.choices import (
    BiasSchedule,
    LoadMode,
    MechanismKind,
    PreloadBalance,
    StiffnessModelKind,
    choices_of,
)
from antibacklash_ros.config.fields import ConfigError, param

RPM = 2.0 * math.pi / 60.0
"""One revolution per minute in rad/s."""

MECHANISM_KINDS = choices_of(MechanismKind)
BIAS_SCHEDULES = choices_of(BiasSchedule)


@dataclass(frozen=True)
class SplitPinionConfig:
    """Spring-loaded split pinion: halves a (driven) and b on one shaft, a torsion spring between."""

    spring_rate: float = param(
        1000.0, 'N*m/rad', 'split_pinion: rate k_t of the torsion spring between the halves (assumed)',
        low=0.0, low_open=True, high=1e9,
    )
    preload_torque: float = param(
        36.0, 'N*m', 'split_pinion: spring torque T_p of the assembled, unloaded pinion; it clamps the '
        'rack tooth between the halves (default 1.5 x the paper\'s 24 N*m)', low=0.0, high=1e5,
    )
    face_fraction: float = param(
        0.5, '', 'split_pinion: share of the pinion face width in each half (mass, inertia and mesh '
        'stiffness scale with it)', low=0.05, high=1.0,
    )
    spring_damping_ratio: float = param(
        0.05, '', 'split_pinion: damping ratio of the spring between the halves (assumed)', low=0.0, high=2.0,
    )


@dataclass(frozen=True)
class DualPinionConfig:
    """Dual pinion: two pinions on the rack, motor torques T1 = T/2 + T_b, T2 = T/2 - T_b."""

    bias_torque: float = param(
        18.0, 'N*m', 'dual_pinion: bias torque T_b pulling the pinions against opposite flanks '
        '(default 1.5 x half the paper\'s 24 N*m)', low=0.0, high=1e5,
    )
    bias_schedule: str = param(
        'constant', 'text', "dual_pinion: 'constant' T_b at every torque; 'fade' T_b (1 - |T|/fade_torque), "
        'down to 0', choices=BIAS_SCHEDULES,
    )
    fade_torque: float = param(
        48.0, 'N*m', "dual_pinion, 'fade': |T| at which the bias has faded to 0", low=0.0, low_open=True,
        high=1e5,
    )
    phase: float = param(
        0.0, '', "dual_pinion: phase of pinion 2's mesh stiffness against pinion 1's, fraction of a cycle",
        low=0.0, high=1.0, high_open=True,
    )


@dataclass(frozen=True)
class MechanismConfig:
    """Which mechanism: the paper's three pinions or a conventional design (MODEL.md)."""

    kind: str = param(
        'three_pinion', 'text', "'three_pinion' (the paper), 'single_pinion' (no antibacklash), "
        "'split_pinion' (spring-loaded), 'dual_pinion' (two biased motors)", choices=MECHANISM_KINDS,
    )
    split_pinion: SplitPinionConfig = field(default_factory=SplitPinionConfig)
    dual_pinion: DualPinionConfig = field(default_factory=DualPinionConfig)


@dataclass(frozen=True)
class PinionConfig:
    """Pinions 1, 2 and 3 (identical, Table 1 of the paper)."""

    teeth: int = param(24, '', 'number of teeth Z', low=6, high=1000)
    module: float = param(0.002, 'm', 'module m', low=0.0, low_open=True, high=0.1)
    pressure_angle: float = param(
        math.radians(14.5), 'rad', 'normal pressure angle (14.5 deg)', low=0.1, high=0.6
    )
    face_width: float = param(0.020, 'm', 'face width', low=0.0, low_open=True, high=1.0)
    mass: float = param(0.222, 'kg', 'mass of one pinion', low=0.0, low_open=True, high=1e3)
    bore_diameter: float = param(
        0.0, 'm', 'bore diameter (hollow-disc inertia, gear body stiffness)', low=0.0, high=1.0
    )
    inertia: float = param(
        0.0,
        'kg*m^2',
        'polar moment of inertia; 0 derives it as a hollow disc of the pitch diameter',
        low=0.0,
        high=1e3,
    )
    addendum_coefficient: float = param(1.0, '', 'addendum / module', low=0.5, high=1.5)
    dedendum_coefficient: float = param(1.25, '', 'dedendum / module', low=0.8, high=2.0)
    root_fillet_coefficient: float = param(
        0.38, '', 'root fillet radius / module of the basic rack', low=0.0, high=0.6
    )
    profile_shift: float = param(0.0, '', 'profile shift coefficient x', low=-1.0, high=1.0)
    youngs_modulus: float = param(2.06e11, 'Pa', "Young's modulus (steel assumed)", low=1e9, high=1e12)
    poisson_ratio: float = param(0.3, '', "Poisson's ratio (steel assumed)", low=0.0, high=0.5)

    @property
    def pitch_radius(self) -> float:
        """Pitch radius R = Z m / 2 [m]."""
        return 0.5 * self.teeth * self.module


@dataclass(frozen=True)
class RackConfig:
    """The rack (Table 1; its '75 teeth' do not fit its 150 mm length, MODEL.md)."""

    mass: float = param(0.683, 'kg', 'mass of the rack', low=0.0, low_open=True, high=1e4)
    face_width: float = param(0.020, 'm', 'face width', low=0.0, low_open=True, high=1.0)
    length: float = param(0.150, 'm', 'length of the toothed rack', low=0.0, low_open=True, high=100.0)
    height: float = param(0.032, 'm', 'total height of the rack', low=0.0, low_open=True, high=1.0)
    addendum_coefficient: float = param(1.0, '', 'addendum / module', low=0.5, high=1.5)
    dedendum_coefficient: float = param(1.25, '', 'dedendum / module', low=0.8, high=2.0)
    youngs_modulus: float = param(2.06e11, 'Pa', "Young's modulus (steel assumed)", low=1e9, high=1e12)
    poisson_ratio: float = param(0.3, '', "Poisson's ratio (steel assumed)", low=0.0, high=0.5)


STIFFNESS_MODELS = choices_of(StiffnessModelKind)
TABLE_ABSCISSAE = ('fraction', 'roll_angle')
TABLE_INTERPOLATIONS = ('cubic', 'linear', 'previous')


@dataclass(frozen=True)
class MeshStiffnessConfig:
    """Mesh stiffness of one kind of mesh as a periodic function of roll angle."""

    model: str = param('wave', 'text', 'constant, wave, table, geometry or fe (finite elements, cached table)',
                       choices=STIFFNESS_MODELS)
    mean: float = param(
        4.48e8, 'N/m', 'mean mesh stiffness (calibrated from Eq. 9 of the paper)', low=0.0,
        low_open=True, high=1e12,
    )
    ratio: float = param(
        1.4, '', 'wave: double- over single-contact stiffness (assumed: Fig. 2 is not given)',
        low=1.0, high=10.0,
    )
    contact_ratio: float = param(
        1.97, '', 'wave: contact ratio (paper: 1.97)', low=1.0, low_open=True, high=2.0, high_open=True,
    )
    transition: float = param(
        0.02, '', 'wave: width of the smoothed contact switch, fraction of a mesh cycle (assumed); '
        '0 = sharp switches (a rectangular wave)',
        low=0.0, high=0.25,
    )
    table_file: str = param(
        '', 'text', 'table: CSV file, two columns (abscissa, stiffness in N/m); fe: the cache antibacklash '
        'stiffness --model fe writes')
    table_abscissa: str = param(
        'fraction', 'text', "table: first column is 'fraction' of a mesh cycle or 'roll_angle' in rad",
        choices=TABLE_ABSCISSAE,
    )
    table_interpolation: str = param(
        'cubic', 'text', "table: 'cubic' periodic spline through the rows, 'linear' between them, or "
        "'previous' (each row's value holds until the next row: sharp switches)",
        choices=TABLE_INTERPOLATIONS,
    )
    geometry_contact_ratio: float = param(
        0.0, '', 'geometry: impose this contact ratio (the paper states 1.97); 0 = from the tooth geometry',
        low=0.0, high=3.0,
    )
    samples: int = param(256, '', 'samples per mesh cycle of the periodic spline', low=8, high=65536)
    contact_load: float = param(
        1000.0, 'N', 'geometry, fe: normal load on one mesh, for the Hertzian contact (paper case: about 1 kN)',
        low=1.0, high=1e7,
    )
    fe_element_size: float = param(
        0.04, '', 'fe: element edge on the loaded flanks / module (convergence check at half of it)',
        low=0.005, high=0.2,
    )


def _rack_pinion_default() -> MeshStiffnessConfig:
    return MeshStiffnessConfig(mean=5.68e8)


@dataclass(frozen=True)
class StiffnessConfig:
    """Mesh stiffness of the four meshes 12, 13, 24, 34."""

    pinion_pinion: MeshStiffnessConfig = field(default_factory=MeshStiffnessConfig)
    rack_pinion: MeshStiffnessConfig = field(default_factory=_rack_pinion_default)
    phases: tuple[float, float, float, float] = param(
        (0.0, 0.0, 0.0, 0.0), '', 'phase of meshes 12, 13, 24, 34 as a fraction of a mesh cycle',
        low=0.0, high=1.0, high_open=True,
    )


@dataclass(frozen=True)
class DampingConfig:
    """Viscous mesh damping c = 2 zeta sqrt(k_mean m_eq) (paper's Eq. 3; ratio assumed)."""

    pinion_pinion_ratio: float = param(0.05, '', 'damping ratio zeta of meshes 12, 13', low=0.0, high=2.0)
    rack_pinion_ratio: float = param(0.05, '', 'damping ratio zeta of meshes 24, 34', low=0.0, high=2.0)
    when_separated: bool = param(
        True, 'bool', 'damping acts while a mesh is separated (true as in the paper, Eq. 3)'
    )


@dataclass(frozen=True)
class BacklashConfig:
    """Backlash b of the dead zone, Eq. 5 (not given by the paper; assumed)."""

    pinion_pinion: float = param(5e-5, 'm', 'backlash b of meshes 12, 13', low=0.0, high=0.01)
    rack_pinion: float = param(5e-5, 'm', 'backlash b of meshes 24, 34', low=0.0, high=0.01)


PRELOAD_BALANCES = choices_of(PreloadBalance)


@dataclass(frozen=True)
class PreloadConfig:
    """Preload by the adjusting screw: delta12 = delta13 = delta1, delta24 = delta34 = delta2."""

    delta1: float = param(2e-6, 'm', 'preload compression delta1 of meshes 12, 13', low=0.0,
                          high=1e-3, runtime=True)
    balance: str = param(
        'force', 'text',
        "delta2: 'force' = delta1 k12/k24 (force balance, MODEL.md), 'paper' = delta1 k24/k12 as printed",
        choices=PRELOAD_BALANCES,
    )


LOAD_MODES = choices_of(LoadMode)


@dataclass(frozen=True)
class LoadConfig:
    """Force on the rack: the paper's constant-speed case or an external load."""

    mode: str = param(
        'constant_speed', 'text',
        "'constant_speed': F = -T/R (paper); 'external': force - viscous v - coulomb sign(v)",
        choices=LOAD_MODES, runtime=True,
    )
    force: float = param(0.0, 'N', 'external: constant force on the rack', low=-1e6, high=1e6, runtime=True)
    viscous: float = param(0.0, 'N*s/m', 'external: viscous friction coefficient', low=0.0, high=1e6,
                           runtime=True)
    coulomb: float = param(0.0, 'N', 'external: Coulomb friction force', low=0.0, high=1e6, runtime=True)
    coulomb_velocity: float = param(
        1e-3, 'm/s', 'external: speed over which Coulomb friction is smoothed (tanh)',
        low=0.0, low_open=True, high=10.0,
    )


@dataclass(frozen=True)
class TravelConfig:
    """Travel limits of the rack. Off in the paper's case (2.5 m/s runs 150 mm out in 60 ms)."""

    limits: bool = param(False, 'bool', 'model end stops at the ends of travel')
    minimum: float = param(-0.075, 'm', 'lower end of travel of the rack', low=-100.0, high=100.0)
    maximum: float = param(0.075, 'm', 'upper end of travel of the rack', low=-100.0, high=100.0)
    stop_stiffness: float = param(1e8, 'N/m', 'stiffness of an end stop', low=0.0, low_open=True,
                                  high=1e12)
    stop_damping: float = param(1e4, 'N*s/m', 'damping of an end stop while in contact', low=0.0,
                                high=1e9)


@dataclass(frozen=True)
class InitialConfig:
    """Initial state: rigid motion at the preloaded equilibrium."""

    speed: float = param(1000 * RPM, 'rad/s', 'initial speed of pinion 1 (1000 rpm)', low=-1e4, high=1e4)
    position: float = param(0.0, 'm', 'initial rack position', low=-100.0, high=100.0)


@dataclass(frozen=True)
class InputConfig:
    """Commands: their initial values and the bounds beyond which they are rejected."""

    torque: float = param(24.0, 'N*m', 'torque T on pinion 1 at start and after a reset (the node: '
                          'setting it commands it; topic commands leave it)', low=-1e4, high=1e4, runtime=True)
    torque_rise_time: float = param(0.0, 's', 'simulate: ramp time of the torque step (0 = step)',
                                    low=0.0, high=100.0)
    max_torque: float = param(1000.0, 'N*m', '|torque| commands above this are rejected', low=0.0,
                              low_open=True, high=1e6, runtime=True)
    max_preload: float = param(1e-4, 'm', 'delta1 preload commands above this are rejected (the N*m preloads of split_pinion '
                               'and dual_pinion are bounded by input.max_torque)', low=0.0,
                               low_open=True, high=1e-3, runtime=True)
    max_rack_force: float = param(1e5, 'N', '|rack force| commands above this are rejected', low=0.0,
                                  low_open=True, high=1e7, runtime=True)
    command_timeout: float = param(
        0.0, 's', 'torque and rack force hold at most this long after their last command, then 0 '
        '(stamped commands older than this are rejected); 0 = off', low=0.0, high=3600.0, runtime=True,
    )


COMMAND_KINDS = ('torque', 'preload', 'rack_force')
"""The commands of the twin, by their topic name: what :func:`check_command` bounds."""


def check_command(kind: str, value: float, limits: InputConfig, name: str | None = None) -> float:
    """The one rule for a command value, wherever it comes from.

    Topic commands (the node), runtime parameters and the values of a configuration
    (``input.torque``, ``preload.delta1``, ``load.force``: the commands at start and after a
    reset) and the commands of a replayed bag all pass here: a value is finite and within
    its ``input.max_*`` bound (the preload within [0, ``input.max_preload``]), or refused.

    Args:
        kind: ``'torque'`` [N m], ``'preload'`` (delta1) [m] or ``'rack_force'`` [N].
        value: The command.
        limits: Anything with ``max_torque``, ``max_preload`` and ``max_rack_force``
            (an :class:`InputConfig`).
        name: Name for the message (e.g. the parameter ``preload.delta1``); ``kind`` if None.

    Returns:
        The value as a float.

    Raises:
        ConfigError: One line naming the value, the bound and the field that sets it.
    """
    label = name or kind
    unit = {'torque': 'N*m', 'preload': 'm', 'rack_force': 'N'}[kind]
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise ConfigError(f'{label} = {value!r}: expected a number in {unit}') from None
    if not math.isfinite(value):
        raise ConfigError(f'{label} = {value!r} {unit}: not a finite number')
    low, high = command_range(kind, limits)
    if low <= value <= high:
        return value
    if kind == 'torque':
        raise ConfigError(f'{label} = {value:g} N*m: |T| above input.max_torque = {limits.max_torque:g} N*m')
    if kind == 'preload':
        raise ConfigError(f'{label} = {value:g} m: allowed [0, {limits.max_preload:g}] m (input.max_preload)')
    raise ConfigError(f'{label} = {value:g} N: |F| above input.max_rack_force = {limits.max_rack_force:g} N')


def command_range(kind: str, limits: InputConfig) -> tuple[float, float]:
    """The closed interval a finite command of ``kind`` must lie in (the one rule of
    :func:`check_command` and :func:`commands_accepted`): ``[-max, max]`` for a torque [N m]
    and a rack force [N], ``[0, max_preload]`` for the preload [m].

    Raises:
        ValueError: For an unknown kind.
    """
    if kind == 'torque':
        return -limits.max_torque, limits.max_torque
    if kind == 'preload':
        return 0.0, limits.max_preload
    if kind == 'rack_force':
        return -limits.max_rack_force, limits.max_rack_force
    raise ValueError(f'unknown command kind {kind!r}')


def commands_accepted(kind: str, values: np.ndarray, limits: InputConfig) -> np.ndarray:
    """:func:`check_command` of many values of one kind at once: True where it takes the value
    (finite and within the bound), False where it refuses it. For a replay's stream of
    commands; ``test_config`` holds the two to the same answer on the edges."""
    low, high = command_range(kind, limits)
    values = np.asarray(values, dtype=float)
    return np.isfinite(values) & (values >= low) & (values <= high)


INTEGRATOR_METHODS = ('exponential', 'rk4')


@dataclass(frozen=True)
class IntegratorConfig:
    """The fixed-step integrator (model/exponential.py, model/kernel.py)."""

    method: str = param(
        'exponential', 'text',
        "'exponential': exact steps while all meshes touch, RK4 substeps otherwise; 'rk4': RK4 only",
        choices=INTEGRATOR_METHODS,
    )
    time_step: float = param(1e-5, 's', 'fixed time step h', low=1e-9, high=1e-4)
    fallback_step: float = param(
        5e-7, 's', 'exponential: longest RK4 substep where a mesh is separated', low=1e-9, high=1e-4
    )

    @property
    def time_step_ns(self) -> int:
        """The step h in whole nanoseconds (a valid configuration's h is one exactly)."""
        return round(self.time_step * 1e9)


@dataclass(frozen=True)
class SimulationConfig:
    """Offline runs (command line, bag replay)."""

    duration: float = param(0.05, 's', 'simulated duration', low=0.0, low_open=True, high=3600.0)
    output_interval: float = param(1e-5, 's', 'interval between output samples (paper: 10 us)',
                                   low=1e-9, high=10.0)


MIN_STATUS_PERIOD = 0.1
"""Shortest ``node.status_period`` [s]: the status is a log line, not a data stream."""


@dataclass(frozen=True)
class NodeConfig:
    """The ROS node: pacing and publishing."""

    publish_rate: float = param(1000.0, 'Hz', 'rate of the output topics and of the timer', low=1.0,
                                high=10000.0)
    real_time_factor: float = param(1.0, '', 'simulated seconds per wall second; 0 = as fast as possible',
                                    low=0.0, high=1e4, runtime=True)
    publish_clock: bool = param(False, 'bool', 'publish simulated time on /clock')
    status_period: float = param(1.0, 's', 'period of the one-line status in the log (0 = off, else at '
                                 'least 0.1)', low=0.0, high=3600.0, runtime=True)
    diagnostics_period: float = param(1.0, 's', 'period of /diagnostics', low=0.01, high=3600.0)
    max_backlog: float = param(0.05, 's', 'simulated time a tick may catch up; beyond it is an overrun',
                               low=0.0, low_open=True, high=10.0)


@dataclass(frozen=True)
class TopicsConfig:
    """Topic names, relative so that namespaces and remapping work."""

    torque: str = param('torque', 'text', 'in: std_msgs/Float64 torque command [N*m] (on the driven pinion; dual_pinion: the demand the motors share)')
    preload: str = param('preload', 'text', 'in: std_msgs/Float64 the mechanism\'s preload: delta1 [m] (three_pinion), spring torque T_p [N*m] '
                         '(split_pinion), bias T_b [N*m] (dual_pinion); refused by single_pinion')
    rack_force: str = param('rack_force', 'text', 'in: std_msgs/Float64 external rack force [N]')
    joint_commands: str = param('joint_commands', 'text', 'in: sensor_msgs/JointState effort commands of the mechanism\'s actuated joints')
    joint_states: str = param('joint_states', 'text', 'out: sensor_msgs/JointState of the mechanism\'s joints')
    dte: str = param('dte', 'text', 'out: std_msgs/Float64 dynamic transmission error [m]')
    mesh_states: str = param('mesh_states', 'text',
                             'out: sensor_msgs/JointState of the meshes (x [m], dx/dt [m/s], F [N])')
    contact: str = param('contact', 'text',
                         'out: std_msgs/Int8MultiArray contact of each mesh (12, 13, 24, 34 for three pinions) '
                         '(1 drive, 0 separated, -1 back)')
    sim_time: str = param('sim_time', 'text',
                          'out: sensor_msgs/TimeReference per tick: time_ref = simulated time [ns], '
                          'header.stamp = the tick\'s ROS time')
    applied_commands: str = param('applied_commands', 'text',
                                  'out: sensor_msgs/JointState of the inputs the simulator used '
                                  '(pinion1_joint [N*m], rack_joint [N], preload [m]) when they change')


@dataclass(frozen=True)
class ErrorsConfig:
    """Manufacturing and assembly errors (model/errors.py). All zero: the ideal mechanism.

    Runout and tooth spacing are gap errors that vary over a revolution of the
    pinions (24 mesh cycles); a centre-distance error is a constant preload error.
    """

    runout: tuple[float, float, float] = param(
        (0.0, 0.0, 0.0), 'm', 'eccentricity e of pinions 1, 2, 3: centre of the teeth from the axis '
        '(radial runout F_r = 2 e)', low=0.0, high=1e-3,
    )
    runout_phase: tuple[float, float, float] = param(
        (0.0, 0.0, 0.0), 'rad', 'direction of each eccentricity at theta = 0, from +x (rack travel) '
        'towards +z (up)', low=-2.0 * math.pi, high=2.0 * math.pi,
    )
    spacing_sigma: tuple[float, float, float] = param(
        (0.0, 0.0, 0.0), 'm', 'random tooth spacing of pinions 1, 2, 3: standard deviation of the '
        'single pitch deviation f_pt', low=0.0, high=1e-3,
    )
    spacing_seed: int = param(0, '', 'seed of the random tooth-spacing errors', low=0, high=2**31 - 1)
    spacing_file: str = param(
        '', 'text', 'explicit tooth spacing: CSV of tooth position errors [m], one row per tooth, '
        'columns pinion1, pinion2, pinion3 (instead of spacing_sigma)',
    )
    centre_distance: tuple[float, float, float, float] = param(
        (0.0, 0.0, 0.0, 0.0), 'm', 'centre-distance deviations of meshes 12, 13, 24, 34 (positive: '
        'further apart); a preload error', low=-1e-3, high=1e-3,
    )
    layout_angle: float = param(
        math.asin(0.032 / 0.048), 'rad', 'lines of centres 1-2 and 1-3 from the normal to the rack '
        '(the URDF: pinions 2 and 3 64 mm apart, asin(32/48))', low=0.0, low_open=True,
        high=0.5 * math.pi, high_open=True,
    )
    samples: int = param(32, '', 'samples per mesh cycle of the gap errors over a revolution', low=1,
                         high=4096)


@dataclass(frozen=True)
class SensorConfig:
    """What the machine's sensors report (model/sensor.py). Off by default: outputs are the model state.

    On, the joint positions are those of encoders (pinions) and a linear scale (rack):
    delayed, quantised to whole counts and with seeded white noise; velocities are delayed
    only; the DTE is computed from the pinion 1 encoder and the rack scale as a machine
    computes it, x_m - R1 theta1_m. Mesh states and contact are the model's (no sensor).
    """

    enabled: bool = param(
        False, 'bool', 'measure joint_states and dte through this sensor model (node and replay alike); '
        'false: the model state exactly',
    )
    counts_per_revolution: tuple[float, float, float] = param(
        (8388608.0, 8388608.0, 8388608.0), '', 'encoder counts per revolution of pinions 1, 2, 3 '
        '(2^23: 18 nm of rack travel on R = 24 mm); 0 = that angle is not quantised', low=0.0, high=1e12,
    )
    rack_scale_pitch: float = param(
        1e-8, 'm', 'resolution of the linear scale on the rack (one count); 0 = not quantised',
        low=0.0, high=1e-2,
    )
    delay: float = param(
        0.0, 's', 'measurement delay: an output at t reports the state at t - delay (linear between '
        'output samples; exact for whole output periods)', low=0.0, high=1.0,
    )
    angle_noise: float = param(
        0.0, 'rad', 'standard deviation of white noise on each pinion angle (before quantisation)',
        low=0.0, high=1.0,
    )
    rack_noise: float = param(
        0.0, 'm', 'standard deviation of white noise on the rack position (before quantisation)',
        low=0.0, high=1e-2,
    )
    seed: int = param(
        0, '', 'seed of the noise: a sample\'s noise depends only on seed, channel and simulated time',
        low=0, high=2**31 - 1,
    )


@dataclass(frozen=True)
class Config:
    """The whole configuration."""

    mechanism: MechanismConfig = field(default_factory=MechanismConfig)
    pinion: PinionConfig = field(default_factory=PinionConfig)
    rack: RackConfig = field(default_factory=RackConfig)
    stiffness: StiffnessConfig = field(default_factory=StiffnessConfig)
    damping: DampingConfig = field(default_factory=DampingConfig)
    backlash: BacklashConfig = field(default_factory=BacklashConfig)
    preload: PreloadConfig = field(default_factory=PreloadConfig)
    load: LoadConfig = field(default_factory=LoadConfig)
    travel: TravelConfig = field(default_factory=TravelConfig)
    initial: InitialConfig = field(default_factory=InitialConfig)
    input: InputConfig = field(default_factory=InputConfig)
    integrator: IntegratorConfig = field(default_factory=IntegratorConfig)
    simulation: SimulationConfig = field(default_factory=SimulationConfig)
    node: NodeConfig = field(default_factory=NodeConfig)
    topics: TopicsConfig = field(default_factory=TopicsConfig)
    errors: ErrorsConfig = field(default_factory=ErrorsConfig)
    sensor: SensorConfig = field(default_factory=SensorConfig)


def check_consistency(config: Config) -> None:
    """Check relations between fields that single-field ranges cannot express.

    Raises:
        ConfigError: Naming the fields involved.
    """
    for name in ('pinion_pinion', 'rack_pinion'):
        mesh: MeshStiffnessConfig = getattr(config.stiffness, name)
        zone = min(mesh.contact_ratio - 1.0, 2.0 - mesh.contact_ratio)
        if mesh.model == 'wave' and mesh.transition >= zone:
            raise ConfigError(
                f'stiffness.{name}.transition = {mesh.transition:g}: must be smaller than the '
                f'shorter contact zone, {zone:g} of a cycle for contact_ratio {mesh.contact_ratio:g}'
            )
        if 0.0 < mesh.geometry_contact_ratio <= 1.0:
            raise ConfigError(
                f'stiffness.{name}.geometry_contact_ratio = {mesh.geometry_contact_ratio:g}: must be 0 '
                '(from the geometry) or above 1'
            )
        if mesh.model in ('table', 'fe') and not mesh.table_file:
            raise ConfigError(f"stiffness.{name}.table_file = '': model '{mesh.model}' needs a CSV file"
                              + (" (antibacklash stiffness --model fe writes it)" if mesh.model == 'fe' else ''))
    load = config.load
    if load.coulomb > 0:
        # Smoothed Coulomb friction acts as a damper of slope F_c / v_c near v = 0; explicit RK4
        # is stable only while h (F_c / v_c) / m < 2.78.
        step = config.integrator.fallback_step if config.integrator.method == 'exponential' \
            else config.integrator.time_step
        rate = load.coulomb / load.coulomb_velocity / config.rack.mass
        if rate * step > 2.0:
            v_min = load.coulomb * step / (2.0 * config.rack.mass)
            raise ConfigError(
                f'load.coulomb = {load.coulomb:g} N with load.coulomb_velocity = {load.coulomb_velocity:g} '
                f'm/s is too stiff for the RK4 step {step:g} s: raise load.coulomb_velocity to at least '
                f'{v_min:.3g} m/s or shorten the step'
            )
    if config.travel.minimum >= config.travel.maximum:
        raise ConfigError(
            f'travel.minimum = {config.travel.minimum:g} must be below travel.maximum = '
            f'{config.travel.maximum:g}'
        )
    if config.travel.limits and not (
        config.travel.minimum < config.initial.position < config.travel.maximum
    ):
        raise ConfigError(
            f'initial.position = {config.initial.position:g}: outside the travel limits '
            f'[{config.travel.minimum:g}, {config.travel.maximum:g}] m'
        )
    if config.pinion.bore_diameter >= 0.9 * 2.0 * config.pinion.pitch_radius:
        raise ConfigError(
            f'pinion.bore_diameter = {config.pinion.bore_diameter:g}: must be well inside the '
            f'pitch diameter {2 * config.pinion.pitch_radius:g} m'
        )
    # The initial commands obey the rule of every command (the node checks topics by it too).
    check_command('torque', config.input.torque, config.input, 'input.torque')
    check_command('preload', config.preload.delta1, config.input, 'preload.delta1')
    # the N m preloads of the other kinds are torque commands pressing flanks together: [0, max_torque]
    preload_torque = {'split_pinion': ('mechanism.split_pinion.preload_torque',
                                       config.mechanism.split_pinion.preload_torque),
                      'dual_pinion': ('mechanism.dual_pinion.bias_torque', config.mechanism.dual_pinion.bias_torque),
                      }.get(config.mechanism.kind)
    if preload_torque is not None and preload_torque[1] > config.input.max_torque:
        raise ConfigError(f'{preload_torque[0]} = {preload_torque[1]:g} N*m: allowed [0, '
                          f'{config.input.max_torque:g}] N*m (input.max_torque), as a preload command is')
    check_command('rack_force', config.load.force, config.input, 'load.force')
    if abs(config.integrator.time_step * 1e9 - config.integrator.time_step_ns) > 1e-6:
        raise ConfigError(
            f'integrator.time_step = {config.integrator.time_step!r}: must be a whole number of '
            f'nanoseconds (simulated time is counted in steps of exact nanoseconds)'
        )
    if 0.0 < config.node.status_period < MIN_STATUS_PERIOD:
        raise ConfigError(
            f'node.status_period = {config.node.status_period:g} s: 0 (off) or at least '
            f'{MIN_STATUS_PERIOD:g} s (one log line per period)'
        )
    node = config.node
    owed = node.real_time_factor / node.publish_rate  # simulated time a tick integrates [s]
    if 2.0 * owed > node.max_backlog:
        # a tick caps what it integrates at max_backlog and counts an overrun: below one tick's
        # due every tick is one (RTF 100 at 1 kHz: 50 achieved, an overrun a tick)
        raise ConfigError(
            f'node.real_time_factor = {node.real_time_factor:g} at node.publish_rate = {node.publish_rate:g} Hz '
            f'is {owed:g} s of simulated time a tick: node.max_backlog = {node.max_backlog:g} s must hold two '
            f'ticks ({2.0 * owed:g} s), else every tick is an overrun (raise it, or lower the factor)'
        )
    timeout, tick = config.input.command_timeout, 1.0 / config.node.publish_rate
    if 0.0 < timeout < 2.0 * tick:
        # A command starts a tick at once and the next tick starts a period later: a shorter
        # hold expires before every tick but the first (the command ignored), and one of about
        # a period flips between the command and the safe one with the timer's jitter.
        raise ConfigError(
            f'input.command_timeout = {timeout:g} s: 0 (off) or at least two ticks, '
            f'2 / node.publish_rate = {2.0 * tick:g} s'
        )
    if config.errors.spacing_file and any(config.errors.spacing_sigma):
        raise ConfigError(
            f'errors.spacing_file = {config.errors.spacing_file!r} and errors.spacing_sigma = '
            f'{list(config.errors.spacing_sigma)!r}: give explicit or random tooth spacing, not both'
        )
    for i, counts in enumerate(config.sensor.counts_per_revolution):
        if not float(counts).is_integer():
            raise ConfigError(f'sensor.counts_per_revolution[{i}] = {counts!r}: expected a whole number '
                              'of counts (0 = not quantised)')
    if config.simulation.output_interval < config.integrator.time_step:
        raise ConfigError(
            f'simulation.output_interval = {config.simulation.output_interval:g}: must not be '
            f'shorter than integrator.time_step = {config.integrator.time_step:g} s'
        )
