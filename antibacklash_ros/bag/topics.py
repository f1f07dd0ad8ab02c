"""Which topics the bag tools read and write, with which message types.

The names come from the ``topics`` section of the configuration, the same one
the node uses, resolved under a namespace the way ROS resolves relative names
(``joint_states`` under ``/twin`` is ``/twin/joint_states``). Any topic can be
overridden by an absolute or relative name for bags recorded under other names.
"""

from __future__ import annotations

import dataclasses
import enum
import re
from dataclasses import dataclass
from typing import TYPE_CHECKING

from antibacklash_ros.bag.errors import BagError

# Joint and mesh names are defined once, in the model (re-exported here for the bag tools).
from antibacklash_ros.model.mechanism import JOINT_NAMES, MESH_NAMES  # noqa: F401

if TYPE_CHECKING:
    from collections.abc import Iterable, Mapping

    from antibacklash_ros.config import Config


class MsgType(str, enum.Enum):
    """ROS 2 message types of the twin's topics (rosbag2 spelling)."""

    FLOAT64 = 'std_msgs/msg/Float64'
    JOINT_STATE = 'sensor_msgs/msg/JointState'
    INT8_MULTI_ARRAY = 'std_msgs/msg/Int8MultiArray'
    TIME_REFERENCE = 'sensor_msgs/msg/TimeReference'


class Role(str, enum.Enum):
    """What a topic carries; the value is its field name in ``topics.*``."""

    TORQUE = 'torque'
    PRELOAD = 'preload'
    RACK_FORCE = 'rack_force'
    JOINT_COMMANDS = 'joint_commands'
    JOINT_STATES = 'joint_states'
    DTE = 'dte'
    MESH_STATES = 'mesh_states'
    CONTACT = 'contact'
    APPLIED_COMMANDS = 'applied_commands'
    SIM_TIME = 'sim_time'

    @property
    def msgtype(self) -> MsgType:
        """Message type of the topic."""
        return _MSGTYPES[self]

    @property
    def is_command(self) -> bool:
        """True for the topics the twin subscribes to."""
        return self in COMMAND_ROLES


_MSGTYPES = {
    Role.TORQUE: MsgType.FLOAT64,
    Role.PRELOAD: MsgType.FLOAT64,
    Role.RACK_FORCE: MsgType.FLOAT64,
    Role.JOINT_COMMANDS: MsgType.JOINT_STATE,
    Role.JOINT_STATES: MsgType.JOINT_STATE,
    Role.DTE: MsgType.FLOAT64,
    Role.MESH_STATES: MsgType.JOINT_STATE,
    Role.CONTACT: MsgType.INT8_MULTI_ARRAY,
    Role.APPLIED_COMMANDS: MsgType.JOINT_STATE,
    Role.SIM_TIME: MsgType.TIME_REFERENCE,
}

COMMAND_ROLES = (Role.TORQUE, Role.PRELOAD, Role.RACK_FORCE, Role.JOINT_COMMANDS)
"""Topics read by the replay."""

OUTPUT_ROLES = (Role.JOINT_STATES, Role.DTE, Role.MESH_STATES, Role.CONTACT, Role.SIM_TIME)
"""Topics written by the replay and compared by ``bag compare`` (``sim_time`` gives the
simulated step of every output, on both sides)."""

TIMEBASE_ROLES = (Role.APPLIED_COMMANDS, Role.SIM_TIME)
"""What the node says it did and when: the inputs it held over each tick and the
simulated time at the end of each tick. A replay with both applies every input at its
exact simulated step (:class:`~antibacklash_ros.bag.replay.CommandTiming` ``applied``)."""


def resolve(name: str, namespace: str = '') -> str:
    """Resolve a topic name as ROS does (without remapping).

    Args:
        name: Relative (``dte``) or absolute (``/twin/dte``) name; ``~`` is not
            meaningful in a bag and is rejected.
        namespace: Namespace of the node, e.g. ``/twin`` or ``twin``; empty for ``/``.

    Returns:
        The absolute name as it appears in a bag.

    Raises:
        BagError: For an empty or private name.

    >>> resolve('dte', 'twin')
    '/twin/dte'
    >>> resolve('/clock', '/twin')
    '/clock'
    """
    name = name.strip()
    if not name or name.startswith('~'):
        raise BagError(f'topic name {name!r}: expected a relative or absolute name')
    if name.startswith('/'):
        full = name
    else:
        ns = namespace.strip().strip('/')
        full = f'/{ns}/{name}' if ns else f'/{name}'
    problem = topic_name_problem(full)
    if problem:
        raise BagError(f'topic name {full!r}' + (f' (namespace {namespace!r})' if namespace else '')
                       + f': not a valid ROS 2 topic name ({problem})')
    return full


_TOKEN = re.compile(r'[A-Za-z_][A-Za-z0-9_]*')


def topic_name_problem(name: str) -> str:
    """Why ``name`` is not a fully qualified ROS 2 topic name (as rmw_validate_full_topic_name
    judges it), or ``''``: absolute, tokens of letters, digits and underscores not starting with
    a digit, one ``/`` between them, none at the end (``bag record`` ended in rclpy's traceback,
    ``bag replay`` wrote such names into bags).

    >>> topic_name_problem('/twin/dte'), topic_name_problem('/1abc/torque'), topic_name_problem('/a//b')
    ('', "token '1abc' starts with a digit", 'empty token (// or a trailing /)')
    """
    if not name.startswith('/'):
        return 'not absolute'
    if name == '/':
        return 'no name after /'
    for token in name[1:].split('/'):
        if not token:
            return 'empty token (// or a trailing /)'
        if token[0].isdigit():
            return f'token {token!r} starts with a digit'
        if not _TOKEN.fullmatch(token):
            return f'token {token!r}: letters, digits and underscores only'
    return ''


@dataclass(frozen=True)
class BagTopics:
    """Absolute bag topic names of every role.

    Attributes:
        torque, preload, rack_force, joint_commands: Command topics.
        joint_states, dte, mesh_states, contact: Output topics.
        applied_commands, sim_time: What the node applied, and the simulated time of each tick.
    """

    torque: str = '/torque'
    preload: str = '/preload'
    rack_force: str = '/rack_force'
    joint_commands: str = '/joint_commands'
    joint_states: str = '/joint_states'
    dte: str = '/dte'
    mesh_states: str = '/mesh_states'
    contact: str = '/contact'
    applied_commands: str = '/applied_commands'
    sim_time: str = '/sim_time'

    @classmethod
    def from_config(
        cls,
        config: Config,
        namespace: str = '',
        overrides: Mapping[str, str] | None = None,
    ) -> BagTopics:
        """Resolve the configured names under a namespace, then apply overrides.

        Args:
            config: Configuration whose ``topics`` section names the topics.
            namespace: Namespace the node ran in (``''`` for the root).
            overrides: ``{role: name}``; relative names resolve under ``namespace``.

        Raises:
            BagError: For an unknown role or a bad name.
        """
        names = {role.value: resolve(getattr(config.topics, role.value), namespace) for role in Role}
        for key, name in (overrides or {}).items():
            if key not in names:
                raise BagError(f'topic override {key}={name}: unknown topic (known: {", ".join(names)})')
            names[key] = resolve(name, namespace)
        by_name: dict[str, str] = {}
        for role, name in names.items():
            if name in by_name:
                # one topic for two roles: a replay wrote two connections of one name (of two types),
                # a recorder failed on the second
                raise BagError(f'topics {by_name[name]} and {role} are both {name}: give each role its own topic')
            by_name[name] = role
        return cls(**names)

    def name(self, role: Role) -> str:
        """Return the topic name of a role."""
        return getattr(self, role.value)

    def role_of(self, topic: str) -> Role | None:
        """Return the role of a topic name, None if it is none of them."""
        for role in Role:
            if self.name(role) == topic:
                return role
        return None

    def items(self, roles: Iterable[Role] = tuple(Role)) -> list[tuple[Role, str]]:
        """Return ``(role, name)`` pairs of the given roles."""
        return [(role, self.name(role)) for role in roles]

    def replace(self, **names: str) -> BagTopics:
        """Return a copy with some names replaced (already absolute)."""
        return dataclasses.replace(self, **names)


def parse_topic_override(text: str) -> tuple[str, str]:
    """Split a ``ROLE=NAME`` option, e.g. ``torque=/machine/motor_torque``.

    Raises:
        BagError: When there is no ``=``.
    """
    role, sep, name = text.partition('=')
    if not sep:
        raise BagError(f'--topic {text!r}: expected ROLE=NAME, e.g. torque=/machine/torque')
    return role.strip(), name.strip()
