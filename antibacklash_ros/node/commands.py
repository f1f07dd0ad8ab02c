"""Checking the twin's commands before they reach the simulator.

A command is rejected, never clipped: a NaN, an infinity or a value beyond the
configured bound (``input.max_torque``, ``input.max_preload``,
``input.max_rack_force``) raises :class:`CommandError` with a one-line reason,
and the simulator keeps its previous command. The rule is the configuration's
:func:`~antibacklash_ros.config.schema.check_command`, so runtime parameters and
configuration files obey the same one. No ROS import here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum
from typing import TYPE_CHECKING

from antibacklash_ros.config.fields import ConfigError
from antibacklash_ros.config.schema import check_command

# The three-pinion kind's joint and mesh names, defined once in the model (re-exported); the node
# itself takes every kind's names from its mechanism (antibacklash_ros.node.layout).
from antibacklash_ros.model.mechanism import JOINT_NAMES, MESH_NAMES  # noqa: F401
from antibacklash_ros.model.mechanisms.base import Input
from antibacklash_ros.node.layout import PRELOAD_NAME, config_value

if TYPE_CHECKING:
    from collections.abc import Sequence

    from antibacklash_ros.config import Config
    from antibacklash_ros.model.mechanisms.base import InputChannel, MechanismModel

PINION1_JOINT, PINION2_JOINT, PINION3_JOINT, RACK_JOINT = JOINT_NAMES

PRELOAD_CHANNEL = PRELOAD_NAME
"""Name of the preload among the inputs of ``applied_commands``."""

APPLIED_COMMAND_NAMES = (PINION1_JOINT, RACK_JOINT, PRELOAD_CHANNEL)
"""The three-pinion kind's ``applied_commands`` names in their fixed order: the actuated joints
(torque on pinion 1 [N m], external rack force [N]), then the preload delta1 [m]
(every kind's: :attr:`antibacklash_ros.node.layout.NodeLayout.applied_names`)."""

RESET_FRAME_ID = 'reset'
"""``header.frame_id`` of an ``applied_commands`` whose tick started from a reset."""


class Command(Enum):
    """The commands the twin accepts, named by their topic's configuration field."""

    TORQUE = 'torque'
    PRELOAD = 'preload'
    RACK_FORCE = 'rack_force'
    JOINT_COMMANDS = 'joint_commands'


class CommandError(ValueError):
    """A command is not finite or out of its allowed range."""


@dataclass(frozen=True)
class CommandLimits:
    """Bounds of the commands (from the ``input`` section).

    Attributes:
        max_torque: Largest |T| accepted [N m].
        max_preload: Largest delta1 accepted [m] (the smallest is 0).
        max_rack_force: Largest |F_rack| accepted [N].
    """

    max_torque: float
    max_preload: float
    max_rack_force: float

    @classmethod
    def from_config(cls, config: Config) -> CommandLimits:
        """Read the bounds of a configuration."""
        inp = config.input
        return cls(inp.max_torque, inp.max_preload, inp.max_rack_force)


def _checked(kind: str, value: float, limits: CommandLimits) -> float:
    try:
        return check_command(kind, value, limits)
    except ConfigError as err:
        raise CommandError(str(err)) from None


def check_torque(value: float, limits: CommandLimits) -> float:
    """Return a torque command on pinion 1 [N m] if it is acceptable (:func:`check_command`).

    Raises:
        CommandError: For a non-finite value or |T| above ``max_torque``.

    >>> check_torque(24.0, CommandLimits(1000.0, 1e-4, 1e5))
    24.0
    """
    return _checked('torque', value, limits)


def check_preload(value: float, limits: CommandLimits) -> float:
    """Return a preload command delta1 [m] if it is acceptable (:func:`check_command`).

    Raises:
        CommandError: For a non-finite or negative value, or one above ``max_preload``.
    """
    return _checked('preload', value, limits)


def check_rack_force(value: float, limits: CommandLimits) -> float:
    """Return an external rack force command [N] if it is acceptable (:func:`check_command`).

    Raises:
        CommandError: For a non-finite value or |F| above ``max_rack_force``.
    """
    return _checked('rack_force', value, limits)


def check_preload_command(preload: InputChannel | None, value: float, limits: CommandLimits,
                          reason: str = 'this mechanism has no preload channel') -> float:
    """Return a command of a mechanism's preload channel if it is acceptable.

    A preload in metres (the three-pinion screw's delta1) obeys :func:`check_preload`; one in
    N m (the split pinion's spring torque T_p, the dual pinion's bias T_b) is a torque that
    only presses flanks together: within [0, ``input.max_torque``].

    Args:
        preload: The mechanism's preload channel (None: it has none).
        value: The command, in the channel's unit.
        limits: Bounds of the commands.
        reason: The refusal when there is no preload channel.

    Raises:
        CommandError: For a kind without a preload, a non-finite or negative value, or one
            above its bound.
    """
    if preload is None:
        raise CommandError(reason)
    if preload.unit == 'm':
        return check_preload(value, limits)
    label = f'preload {preload.name.value}'
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise CommandError(f'{label} = {value!r}: expected a number in {preload.unit}') from None
    if not math.isfinite(value):
        raise CommandError(f'{label} = {value!r} {preload.unit}: not a finite number')
    if not 0.0 <= value <= limits.max_torque:
        raise CommandError(f'{label} = {value:g} {preload.unit}: allowed [0, {limits.max_torque:g}] '
                           f'{preload.unit} (input.max_torque)')
    return value


@dataclass(frozen=True)
class EffortCommand:
    """What a ``joint_commands`` message asks for; None where it says nothing.

    Attributes:
        torque: The torque command [N m] (three pinions: the effort of ``pinion1_joint``;
            dual pinion: the sum of both motor torques).
        rack_force: Effort of ``rack_joint``: external rack force [N].
        preload: The preload channel's value the efforts imply (dual pinion: the bias
            (T1 - T2) / 2 [N m]), else None.
    """

    torque: float | None
    rack_force: float | None
    preload: float | None = None


def parse_joint_command(
    names: Sequence[str], efforts: Sequence[float], limits: CommandLimits, mechanism: MechanismModel
) -> EffortCommand:
    """Read the efforts of a ``sensor_msgs/JointState`` command for a mechanism.

    The mechanism maps the efforts of its actuated joints to its commands
    (``commands_from_efforts``: for three pinions ``pinion1_joint`` -> torque, ``rack_joint``
    -> rack force); its other joints (idlers, which have no actuator) are ignored; a name
    that is not a joint of this mechanism (one of another kind, a typo) rejects the message.
    The message is taken whole or not at all.

    Args:
        names: Joint names of the message.
        efforts: Their efforts [N m for pinions, N for the rack].
        limits: Bounds of the commands.
        mechanism: The mechanism the twin runs.

    Returns:
        The torque, rack force and preload asked for.

    Raises:
        CommandError: When names and efforts differ in length, a name repeats, a name is
            not a joint of the mechanism, no actuated joint is named, an effort is not
            finite or a command is not acceptable.
    """
    if len(names) != len(efforts):
        raise CommandError(
            f'joint_commands: {len(names)} names but {len(efforts)} efforts (effort commands needed)'
        )
    values = dict(zip(names, (float(e) for e in efforts), strict=True))
    if len(values) != len(names):
        raise CommandError('joint_commands: a joint name appears twice')
    kind = mechanism.kind.value
    for name, value in values.items():
        if name in mechanism.joint_names and not math.isfinite(value):
            raise CommandError(f'joint_commands: effort of {name} = {value!r}: not a finite number')
    try:
        commands = mechanism.commands_from_efforts(values)
    except ValueError as err:
        raise CommandError(f'joint_commands ({kind}): {err}') from None
    torque = commands.get(Input.TORQUE.value)
    force = commands.get(Input.RACK_FORCE.value)
    preload = mechanism.preload
    implied = None if preload is None else commands.get(preload.name.value)
    return EffortCommand(
        torque=None if torque is None else check_torque(torque, limits),
        rack_force=None if force is None else check_rack_force(force, limits),
        preload=None if implied is None else check_preload_command(preload, implied, limits),
    )


@dataclass(frozen=True)
class Inputs:
    """What the integrator is given over a tick (the effort of ``applied_commands``).

    Attributes:
        torque: The torque command [N m] (on pinion 1 for three pinions).
        rack_force: External rack force [N] (acts with ``load.mode: external``).
        preload: The value of the mechanism's preload channel, in its unit (delta1 [m] for
            three pinions, T_p or T_b [N m]; 0 for a kind without a preload).
    """

    torque: float
    rack_force: float
    preload: float

    @classmethod
    def from_config(cls, config: Config, preload_field: str | None = 'preload.delta1') -> Inputs:
        """The commands at start and after a reset: ``input.torque``, ``load.force`` and the preload.

        Args:
            config: The configuration.
            preload_field: The field of the preload's initial value (the channel's
                ``config_field``; None: the kind has no preload, 0).
        """
        preload = 0.0 if preload_field is None else config_value(config, preload_field)
        return cls(config.input.torque, config.load.force, preload)

    @property
    def delta1(self) -> float:
        """The preload value (named for the three-pinion screw's delta1 [m])."""
        return self.preload

    def safe(self) -> Inputs:
        """The safe command of a command timeout: no torque, no rack force, the preload kept.

        The preload is the setting of the adjusting screw (or spring, or bias), not a drive
        command: removing it would let the teeth separate.
        """
        return Inputs(SAFE_TORQUE, SAFE_RACK_FORCE, self.preload)

    def as_tuple(self) -> tuple[float, float, float]:
        """``(torque, rack_force, preload)``, the order of :data:`APPLIED_COMMAND_NAMES`."""
        return (self.torque, self.rack_force, self.preload)


SAFE_TORQUE = 0.0
"""Torque on pinion 1 after a command timeout [N m]."""

SAFE_RACK_FORCE = 0.0
"""External rack force after a command timeout [N]."""


@dataclass(frozen=True)
class CommandTimeout:
    """The command timeout rule of the twin (``input.command_timeout``), on one clock in ns.

    The drive commands (torque and rack force, from their topics, ``joint_commands`` or
    their parameters, and the initial ones at start and after a reset) hold for at most
    ``timeout_ns``: a tick that starts later than that after the last drive command runs
    on :meth:`Inputs.safe`, until the next drive command. A command's time is its receipt,
    or its header stamp when it has one that is not later than its receipt (a stamp in
    the future cannot extend it); a stamped command received more than ``timeout_ns``
    after its stamp is stale and rejected. The node uses the clock of its output stamps
    (ROS time, or simulated time with ``node.publish_clock``); a replay passes bag
    timestamps. ``timeout_ns`` 0 switches it off.

    Attributes:
        timeout_ns: The timeout [ns]; 0 = off.

    >>> rule = CommandTimeout(100_000_000)
    >>> rule.expired(last_ns=0, now_ns=100_000_000), rule.expired(0, 100_000_001)
    (False, True)
    """

    timeout_ns: int

    @classmethod
    def from_config(cls, config: Config) -> CommandTimeout:
        """The rule of ``input.command_timeout`` [s]."""
        return cls(round(config.input.command_timeout * 1e9))

    @property
    def enabled(self) -> bool:
        """The timeout is on."""
        return self.timeout_ns > 0

    def command_time(self, stamp_ns: int, received_ns: int) -> int:
        """When a command's hold starts: its stamp (0 = unstamped) or its receipt, the earlier."""
        return min(stamp_ns, received_ns) if stamp_ns > 0 else received_ns

    def stale(self, stamp_ns: int, received_ns: int) -> bool:
        """A stamped command that arrived more than the timeout after its stamp."""
        return self.enabled and stamp_ns > 0 and received_ns - stamp_ns > self.timeout_ns

    def expired(self, last_ns: int, now_ns: int) -> bool:
        """The last drive command (at ``last_ns``) no longer holds at ``now_ns``."""
        return self.enabled and now_ns - last_ns > self.timeout_ns

    @staticmethod
    def hold_start(last_ns: int, now_ns: int) -> int:
        """Where the hold of the last drive command counts from at ``now_ns``: ``last_ns``, or
        ``now_ns`` when the clock went back before it (a ``/clock`` restarted or rewound, the
        system clock stepped back, ``use_sim_time`` switched on), so that a jump back cannot
        stretch the hold until the clock is past the command again. Bag times never go back, so
        in a replay this is always ``last_ns``.

        >>> CommandTimeout.hold_start(last_ns=101, now_ns=150), CommandTimeout.hold_start(101, 50)
        (101, 50)
        """
        return min(last_ns, now_ns)


def inputs_in_force(commanded: Inputs, last_ns: int, now_ns: int, rule: CommandTimeout) -> Inputs:
    """The inputs a tick starting at ``now_ns`` runs on (the one rule for node and replay).

    Args:
        commanded: The last accepted commands.
        last_ns: Time of the last drive command (see :meth:`CommandTimeout.command_time`).
        now_ns: Start of the tick, on the same clock.
        rule: The timeout.

    Returns:
        ``commanded``, or its safe version once the drive commands timed out.
    """
    return commanded.safe() if rule.expired(last_ns, now_ns) else commanded
