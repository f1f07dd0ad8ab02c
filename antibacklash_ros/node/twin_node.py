"""The digital-twin node: the antibacklash model advanced in real time on ROS 2 topics.

Run it with the default configuration::

    antibacklash-twin --ros-args --params-file config/antibacklash.yaml

A tick thread wakes at ``node.publish_rate`` on the steady clock. Each tick takes the
inputs in force (the last accepted commands, or the safe ones after a command timeout),
integrates exactly the elapsed steady-clock time times ``node.real_time_factor`` (see
:mod:`antibacklash_ros.node.pacing`) and publishes the joint states, the mesh states,
the contact states, the dynamic transmission error, the inputs when they changed
(``applied_commands``) and the simulated time (``sim_time``), all stamped with the
tick's ROS time (TIMEBASE.md of the project). The messages are pre-serialized CDR
(:mod:`antibacklash_ros.node.wire`). Commands, services and parameter changes are
handled by rclpy's EventsExecutor in the main thread (:func:`serve`); a lock keeps them between two ticks, so
the inputs of a tick are constant over all its steps. Diagnostics and the status line
are published by the tick thread when due.

The node holds no physics: the model is :class:`~antibacklash_ros.model.simulator.Simulator`.
"""

from __future__ import annotations

import contextlib
import dataclasses
import difflib
import gc
import math
import sys
import threading
import time
import traceback
import warnings
import xml.etree.ElementTree as ET
from collections import Counter
from pathlib import Path
from typing import TYPE_CHECKING

import rclpy
import yaml
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import SetParametersResult
from rclpy.exceptions import (
    InvalidParameterTypeException,
    InvalidParameterValueException,
    InvalidTopicNameException,
)
from rclpy.executors import Executor, ExternalShutdownException
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.validate_topic_name import validate_topic_name
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState, TimeReference
from std_msgs.msg import Float64, Int8MultiArray
from std_srvs.srv import SetBool, Trigger

from antibacklash_ros.config import ConfigError, config_from_mapping, iter_fields, replace_fields, safe_load_yaml
from antibacklash_ros.config.fields import check_value
from antibacklash_ros.config.loader import NODE_NAME, ROS_OWN_PARAMETERS
from antibacklash_ros.config.schema import InputConfig, NodeConfig, PreloadConfig, TopicsConfig
from antibacklash_ros.model.mechanisms.base import get_command
from antibacklash_ros.model.mechanisms.registry import build_mechanism
from antibacklash_ros.model.sensor import SensorModel
from antibacklash_ros.model.simulator import DivergedError, Simulator
from antibacklash_ros.node import startup
from antibacklash_ros.node.commands import (
    Command,
    CommandError,
    CommandLimits,
    CommandTimeout,
    Inputs,
    check_preload_command,
    check_rack_force,
    check_torque,
    inputs_in_force,
    parse_joint_command,
)
from antibacklash_ros.node.layout import URDF_KIND, NodeLayout, urdf_joint_names
from antibacklash_ros.node.messages import OutputMessages, stamp, status_line
from antibacklash_ros.node.pacing import Pacer, clock_notes, pacing_notes
from antibacklash_ros.node.parameters import coerce, coerce_parameter, descriptor, from_ros, to_ros
from antibacklash_ros.node.qos import APPLIED_QOS, COMMAND_QOS, OUTPUT_QOS, SERVICE_QOS

if TYPE_CHECKING:
    from collections.abc import Callable, Iterator, Sequence

    from rclpy.parameter import Parameter

    from antibacklash_ros.config import Config
    from antibacklash_ros.model.simulator import Snapshot


WARM_UP = 1e-3
"""Simulated time [s] integrated (and then reset) at start-up to compile the integrator."""

DISCOVERY_WAIT = 0.5
"""Least time [s] after the node is created before it looks for a namesake in the graph."""

START_GRACE = 5.0
"""For this long [s] after it starts ticking, a twin that finds a namesake still refuses to run
(discovery can take seconds on a loaded machine); after it, it reports the namesake instead."""

LOG_THROTTLE = 1.0
"""The command timeout's expiry and clearing are logged at most this often [s] (a stream of
commands a little slower than the timeout flips them every command; /diagnostics and
``applied_commands`` show each)."""

NAMESAKE_CHECK = 0.1
"""Period [s] of the namesake check during START_GRACE."""

YIELD = 50e-6
"""Pause [s] of a late tick thread while a callback waits for the lock."""

EARLY_TICK = 0.5
"""A command brings the next tick forward, but not to less than this fraction of a period
after the previous tick (the tick rate stays below twice the publish rate)."""

DRIVE_PARAMETERS = frozenset({'input.torque', 'load.force'})
"""Parameters that are drive commands too (setting one restarts the command timeout)."""


class StartupError(ConfigError):
    """The node cannot start as configured (one line, exit status 2)."""


class AntibacklashTwin(Node):
    """The twin: parameters, publishers, subscriptions, services and the tick thread.

    Args:
        node_name: Name of the node.
        command_line: The process arguments, whose ``-p`` values are checked against the
            schema (rcl drops some silently, :func:`~antibacklash_ros.node.startup.command_line_parameters`).
        **kwargs: Passed to :class:`rclpy.node.Node` (namespace, parameter_overrides, ...).

    Raises:
        ConfigError: When the parameters do not form a valid configuration, a topic name
            is invalid or another node of the same name is running (all one line).
    """

    def __init__(self, node_name: str = NODE_NAME, *, command_line: Sequence[str] = (),
                 **kwargs: object) -> None:
        super().__init__(node_name, **kwargs)
        created = time.monotonic()
        self._fields = {info.name: info for info in iter_fields()}
        self._config = config = self._declare_parameters(command_line)
        _check_topic_names(config)
        with self._warnings_to_log():
            self._sim = Simulator.from_config(config)
        self._sim.prefetch_tables = True  # a contact state first entered does not stall a tick for its tables
        # Names, sizes and command routes of this mechanism kind (mechanism.kind is read-only).
        self._layout = layout = NodeLayout.of(self._sim.mechanism)
        self._lock = threading.Lock()
        self._limits = CommandLimits.from_config(config)
        self._timeout = CommandTimeout.from_config(config)
        self._period = 1.0 / config.node.publish_rate
        self._pacer = Pacer(self._period, config.node.real_time_factor, config.node.max_backlog)
        self._out = OutputMessages(self.get_fully_qualified_name(), layout)
        self._sensor = SensorModel.from_config(config)  # sensor.* are read-only: off = the state itself
        self._rejected: Counter[str] = Counter()
        self._rejected_reported = 0
        self._steps_before_reset = 0
        self._step_ns = config.integrator.time_step_ns
        self._commands = self._initial_inputs(config)
        self._last_drive_ns: int | None = None  # None: from the next tick's stamp (start, reset)
        self._timed_out = False
        self._last_inputs: Inputs | None = None
        self._reset_pending = False
        self._paused = False
        self._diverged_reason = ''
        self._namesakes = 0
        self._diagnostics_ros_ns: int | None = None  # ROS time at the last report (use_sim_time)
        self._clock_warned = False
        self._failure: BaseException | None = None
        self._stop = threading.Event()
        self._waiting = 0  # callbacks waiting for the lock
        self._wake = threading.Event()  # set by a command: tick now rather than at the next period
        self.add_pre_set_parameters_callback(self._coerce_parameters)
        self.add_on_set_parameters_callback(self._validate_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)

        topics = config.topics
        self._joint_pub = self.create_publisher(JointState, topics.joint_states, OUTPUT_QOS)
        self._mesh_pub = self.create_publisher(JointState, topics.mesh_states, OUTPUT_QOS)
        self._contact_pub = self.create_publisher(Int8MultiArray, topics.contact, OUTPUT_QOS)
        self._dte_pub = self.create_publisher(Float64, topics.dte, OUTPUT_QOS)
        self._applied_pub = self.create_publisher(JointState, topics.applied_commands, APPLIED_QOS)
        self._sim_time_pub = self.create_publisher(TimeReference, topics.sim_time, OUTPUT_QOS)
        self._clock_pub = (
            self.create_publisher(ClockMsg, '/clock', OUTPUT_QOS) if config.node.publish_clock else None
        )
        self._diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', OUTPUT_QOS)

        self.create_subscription(Float64, topics.torque, self._on_torque, COMMAND_QOS)
        self.create_subscription(Float64, topics.preload, self._on_preload, COMMAND_QOS)
        self.create_subscription(Float64, topics.rack_force, self._on_rack_force, COMMAND_QOS)
        self.create_subscription(JointState, topics.joint_commands, self._on_joint_command, COMMAND_QOS)

        self.create_service(Trigger, '~/reset', self._on_reset, qos_profile=SERVICE_QOS)
        self.create_service(SetBool, '~/pause', self._on_pause, qos_profile=SERVICE_QOS)

        self._warm_up()
        self._refuse_namesake(created)
        self._describe_mechanism()
        now = time.monotonic()
        self._next_diagnostics = now + config.node.diagnostics_period
        self._next_status = now + config.node.status_period
        self._status_mark = (now, 0)
        self._grace_end = now + START_GRACE
        self._next_namesake_check = now
        # Start-up made many long-lived objects (numba, numpy, rclpy): keep the cyclic garbage
        # collector off them, or its full passes stall a tick for milliseconds now and then.
        gc.collect()
        gc.freeze()
        self._pacer.start()
        self._thread = threading.Thread(target=self._run, name=f'{node_name}_ticks', daemon=True)
        self._thread.start()
        self.get_logger().info(
            f'running at {config.node.publish_rate:g} Hz, real-time factor '
            f'{config.node.real_time_factor:g}, time step {config.integrator.time_step:g} s, '
            f'stiffness {config.stiffness.pinion_pinion.model}/{config.stiffness.rack_pinion.model}; '
            f'publishing {self._joint_pub.topic_name}, {self._dte_pub.topic_name}, '
            f'{self._sim_time_pub.topic_name}'
        )

    @property
    def simulator(self) -> Simulator:
        """The model this node advances (for embedding and fault-injection tests)."""
        return self._sim

    @property
    def config(self) -> Config:
        """The configuration in force (parameters as last accepted)."""
        return self._config

    def destroy_node(self) -> None:
        """Stop the tick thread, then destroy the node."""
        self.stop()
        super().destroy_node()

    def stop(self) -> None:
        """Stop the tick thread (idempotent); the outputs stop."""
        self._stop.set()
        self._wake.set()
        thread = getattr(self, '_thread', None)
        if thread is not None and thread is not threading.current_thread():
            thread.join()

    def _initial_inputs(self, config: Config) -> Inputs:
        """The commands at start and after a reset (the preload from the kind's own field)."""
        preload = self._layout.preload
        return Inputs.from_config(config, None if preload is None else preload.config_field)

    def _describe_mechanism(self) -> None:
        """Log the kind, its joints and its preload; warn when the URDF lacks joints it publishes."""
        layout = self._layout
        preload = (f'/preload sets {layout.preload.name.value} [{layout.preload.unit}] '
                   f'({layout.preload.description})' if layout.preload is not None
                   else 'no preload: /preload commands are refused')
        self.get_logger().info(
            f'mechanism {layout.kind.value}: joints {", ".join(layout.joint_names)}; meshes '
            f'{", ".join(layout.mesh_names)}; joint_commands drive {", ".join(layout.actuated_joints)}; {preload}')
        urdf = _installed_urdf()
        if urdf is None:
            if layout.kind.value != URDF_KIND:
                self.get_logger().warning(
                    f'mechanism.kind {layout.kind.value}: the package URDF (the {URDF_KIND} mechanism only) '
                    'was not found to compare joint names; robot_state_publisher cannot place these joints')
            return
        try:
            joints = urdf_joint_names(urdf)
        except (OSError, ET.ParseError) as err:
            self.get_logger().warning(f'{urdf}: cannot read the URDF to compare joint names ({err})')
            return
        warning = layout.urdf_warning(joints)
        if warning is not None:
            self.get_logger().warning(warning)

    def _warm_up(self) -> None:
        """Compile the integrator and build its tables before the clock starts, then reset.

        The first steps of a process compile the kernel (unless numba's cache has it: one
        line says which, and how long it takes) and tabulate the exact step; the simulator
        keeps both across a reset.
        """
        cached = startup.integrator_cached()
        self.get_logger().info(startup.warm_up_notice(cached))
        start = time.monotonic()
        # Cached, the warm-up takes a second: a Ctrl-C waits for its end. Compiling takes up to
        # COMPILE_SECONDS: a Ctrl-C is not held then (rclpy has shut the context down, so the
        # start ends when the compile returns, rarely after numba's "Exception ignored" lines).
        hold = startup.held_interrupts() if cached else contextlib.nullcontext()
        with hold, contextlib.suppress(DivergedError):
            self._sim.advance(WARM_UP)
            self._sim.snapshot()  # its compiled code too
        self._sim.reset()
        self._sim.prepare_start_tables(stop=lambda: not self.context.ok())
        if not self.context.ok():
            # SIGTERM or Ctrl-C during the start (rclpy shut the context down): end now, and log
            # nothing more (rosout is gone: 'Failed to publish log message to rosout')
            raise ExternalShutdownException
        self.get_logger().info(f'integrator ready in {time.monotonic() - start:.1f} s')

    def _namesake_count(self) -> int:
        """Other nodes in the ROS graph with this node's fully qualified name."""
        me = (self.get_name(), self.get_namespace())
        return sum(1 for entry in self.get_node_names_and_namespaces() if entry == me) - 1

    def _refuse_namesake(self, created: float) -> None:
        """Refuse to start beside a node of the same name (their outputs would interleave)."""
        deadline = created + DISCOVERY_WAIT
        while True:
            self._raise_if_namesake()
            if time.monotonic() >= deadline:
                return
            time.sleep(0.05)

    def _raise_if_namesake(self) -> None:
        if self._namesake_count() > 0:
            raise StartupError(
                f'another node named {self.get_fully_qualified_name()} is running: stop it, or start '
                'this one under another name (-r __node:=NAME) or namespace (-r __ns:=/NS); '
                'a killed node stays in the graph for up to 20 s'
            )

    # Parameters -----------------------------------------------------------------------------

    def _declare_parameters(self, command_line: Sequence[str]) -> Config:
        """Declare one parameter per configuration field and read the configuration.

        Raises:
            ConfigError: For an unknown parameter (a typo in a file or on the command line), a
                value of the wrong type or out of range, or an inconsistent configuration.
        """
        overrides = getattr(self, '_parameter_overrides', {})
        unknown = sorted(set(overrides) - set(self._fields) - ROS_OWN_PARAMETERS)
        if unknown:
            raise StartupError(_unknown(unknown[0], self._fields))
        for raw_name, raw in startup.command_line_parameters(command_line):
            node, sep, name = raw_name.rpartition(':')
            if sep and node not in (self.get_name(), self.get_fully_qualified_name()):
                continue
            if name in ROS_OWN_PARAMETERS:
                continue
            if name not in self._fields:
                raise StartupError(_unknown(name, self._fields))
            info = self._fields[name]
            value = coerce(info, _yaml_value(raw))
            try:
                check_value(name, from_ros(info, value), info.spec, info.kind)
            except ConfigError as err:
                raise StartupError(f'-p {raw_name}:={raw}: {err}') from None
        # ROS reads `0` in a parameter file as an integer and `1e-6` as text; a double field takes
        # them (Jazzy has no public hook for overrides, and pre-set callbacks skip declaration).
        for name, param in list(overrides.items()):
            if name in self._fields:
                overrides[name] = coerce_parameter(self._fields[name], param)
        self.declare_parameters('', [
            (info.name, to_ros(info, info.default), descriptor(info)) for info in self._fields.values()
        ])
        values = {name: from_ros(info, self.get_parameter(name).value)
                  for name, info in self._fields.items()}
        return config_from_mapping(values)

    def _coerce_parameters(self, params: list[Parameter]) -> list[Parameter]:
        """Pre-set: turn integers and numeric text into doubles for double fields."""
        return [coerce_parameter(self._fields[p.name], p) if p.name in self._fields else p
                for p in params]

    def _changes(self, params: list[Parameter]) -> dict[str, object]:
        return {p.name: from_ros(self._fields[p.name], p.value) for p in params if p.name in self._fields}

    def _validate_parameters(self, params: list[Parameter]) -> SetParametersResult:
        """On-set: accept only changes that keep the configuration valid (commands by their rule)."""
        changes = self._changes(params)
        if changes:
            try:
                config = replace_fields(self._config, changes)
                self._check_commands_in_force(config, changes)
            except (ConfigError, CommandError) as err:
                return SetParametersResult(successful=False, reason=str(err))
        return SetParametersResult(successful=True)

    def _check_commands_in_force(self, config: Config, changes: dict[str, object]) -> None:
        """New command bounds must hold the commands in force, not only the parameters' ones
        (``input.max_torque`` 25 was taken while a 30 N m command from /torque went on).

        Raises:
            CommandError: Naming the bound, the command in force and what to do.
        """
        bounds = {'input.max_torque', 'input.max_rack_force', 'input.max_preload'}
        if not bounds & set(changes):
            return
        limits, commands, layout = CommandLimits.from_config(config), self._commands, self._layout
        checks = [('torque', 'input.torque', 'N*m', lambda v: check_torque(v, limits)),
                  ('rack force', 'load.force', 'N', lambda v: check_rack_force(v, limits))]
        if layout.preload is not None:
            checks.append(('preload', layout.preload.config_field, layout.preload.unit,
                           lambda v: check_preload_command(layout.preload, v, limits)))
        for (what, field, unit, check), value in zip(
                checks, (commands.torque, commands.rack_force, commands.preload), strict=False):
            if field in changes:
                continue  # set by the same call: the parameter's own rule holds it
            try:
                check(value)
            except CommandError as err:
                raise CommandError(f'{", ".join(sorted(bounds & set(changes)))}: the {what} in force, {value:g} '
                                   f'{unit}, is outside it ({err}); command one inside first') from None

    def _apply_parameters(self, params: list[Parameter]) -> None:
        """Post-set: apply accepted changes between two ticks."""
        changes = self._changes(params)
        if changes:
            with self._between_ticks():
                old, self._config = self._config, replace_fields(self._config, changes)
                self._apply_config(old, set(changes))

    def _apply_config(self, old: Config, names: set[str]) -> None:
        config, sim = self._config, self._sim
        commands = self._commands
        if 'input.torque' in names:
            commands = dataclasses.replace(commands, torque=config.input.torque)
        preload = self._layout.preload
        if preload is not None and preload.config_field in names:
            commands = dataclasses.replace(commands, preload=self._initial_inputs(config).preload)
        elif 'preload.delta1' in names:
            where = ('it has no preload' if preload is None else
                     f'its preload is {preload.config_field} at start, /preload at run time')
            self.get_logger().warning(f'preload.delta1 (the three-pinion screw) does not act on mechanism.kind '
                                      f'{self._layout.kind.value}: {where}')
        self._commands = commands
        if names & DRIVE_PARAMETERS:
            self._drive_commanded(self._rule_now_ns())
        self._limits = CommandLimits.from_config(config)
        self._timeout = CommandTimeout.from_config(config)
        if self._timed_out and not self._timeout.enabled:
            self._timed_out = False  # the safe commands hold until the next command, with no timeout
            self.get_logger().info('command timeout switched off: torque 0, rack force 0 until the next command')
        if 'node.real_time_factor' in names:
            self._pacer.set_real_time_factor(config.node.real_time_factor)
        if 'node.status_period' in names:
            self._next_status = time.monotonic() + config.node.status_period
        if _physical(config) != _physical(old):
            start = time.monotonic()
            with self._warnings_to_log():
                sim.set_mechanism(build_mechanism(config))
            held = time.monotonic() - start
            self._pacer.start()  # the simulation was held, not late: owe nothing for it
            self.get_logger().info(f'mechanism rebuilt in {held:.3f} s (simulation held meanwhile)')
        self.get_logger().info(f'parameters changed: {", ".join(sorted(names))}')

    @contextlib.contextmanager
    def _warnings_to_log(self) -> Iterator[None]:
        """Log each distinct warning of the block (undercut, interference) once on the node's logger."""
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter('always')
            yield
        for text in dict.fromkeys(str(w.message) for w in caught):
            self.get_logger().warning(text)

    @contextlib.contextmanager
    def _between_ticks(self) -> Iterator[None]:
        """Hold the tick thread's lock (for callbacks): the change falls between two ticks.

        The tick thread gives way at its next tick's end when a callback waits, so a
        callback never waits more than one tick, even when the ticks run back to back.
        """
        self._waiting += 1
        try:
            with self._lock:
                yield
        finally:
            self._waiting -= 1

    def _poke(self) -> None:
        """A new command: wake the tick thread for a tick now, and let it have the GIL at once."""
        self._wake.set()
        time.sleep(0)

    # Commands (executor thread) -------------------------------------------------------------

    def _rule_now_ns(self) -> int:
        """Now on the clock of the stamps and of the command timeout [ns]: ROS time.

        Without ``use_sim_time`` ROS time is the system clock (rcl reads CLOCK_REALTIME),
        which ``time.time_ns`` reads at a tenth of the cost; with it, the ``/clock`` time;
        when the twin publishes ``/clock`` itself, its simulated time.
        """
        if self._clock_pub is not None:
            return self._time_ref_ns()
        clock = self.get_clock()
        if not clock.ros_time_is_active:
            return time.time_ns()
        return clock.now().nanoseconds

    def _drive_commanded(self, at_ns: int) -> None:
        """A torque or rack force command was accepted at ``at_ns``: the timeout restarts."""
        self._last_drive_ns = at_ns
        if self._timed_out:
            self._timed_out = False
            self.get_logger().info('drive commands again: command timeout cleared', throttle_duration_sec=LOG_THROTTLE)

    def _on_torque(self, msg: Float64) -> None:
        value = self._checked(Command.TORQUE, check_torque, msg.data)
        if value is not None:
            with self._between_ticks():
                self._commands = dataclasses.replace(self._commands, torque=value)
                self._drive_commanded(self._rule_now_ns())
            self._poke()

    def _on_preload(self, msg: Float64) -> None:
        layout = self._layout
        try:
            value = check_preload_command(layout.preload, msg.data, self._limits, layout.no_preload_reason())
        except CommandError as err:
            self._reject(Command.PRELOAD, err)
            return
        with self._between_ticks():
            self._commands = dataclasses.replace(self._commands, preload=value)
        self._poke()

    def _on_rack_force(self, msg: Float64) -> None:
        value = self._checked(Command.RACK_FORCE, check_rack_force, msg.data)
        if value is not None:
            with self._between_ticks():
                self._commands = dataclasses.replace(self._commands, rack_force=value)
                self._drive_commanded(self._rule_now_ns())
            self._poke()
            self._note_rack_force()

    def _on_joint_command(self, msg: JointState) -> None:
        received = self._rule_now_ns()
        stamp_ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        timeout = self._timeout
        try:
            if timeout.stale(stamp_ns, received):
                raise CommandError(
                    f'joint_commands: stamp {(received - stamp_ns) * 1e-9:.3f} s old, older than '
                    f'input.command_timeout = {timeout.timeout_ns * 1e-9:g} s')
            command = parse_joint_command(msg.name, msg.effort, self._limits, self._sim.mechanism)
        except CommandError as err:
            self._reject(Command.JOINT_COMMANDS, err)
            return
        with self._between_ticks():
            commands = self._commands
            if command.torque is not None:
                commands = dataclasses.replace(commands, torque=command.torque)
            if command.rack_force is not None:
                commands = dataclasses.replace(commands, rack_force=command.rack_force)
            if command.preload is not None:  # the dual pinion's bias from its two motor torques
                commands = dataclasses.replace(commands, preload=command.preload)
            self._commands = commands
            self._drive_commanded(timeout.command_time(stamp_ns, received))
        self._poke()
        if command.rack_force is not None:
            self._note_rack_force()

    def _checked(self, kind: Command, check: Callable[[float, CommandLimits], float],
                 value: float) -> float | None:
        try:
            return check(value, self._limits)
        except CommandError as err:
            self._reject(kind, err)
            return None

    def _reject(self, kind: Command, err: CommandError) -> None:
        self._rejected[kind.value] += 1
        self.get_logger().warning(f'rejected {kind.value} command: {err}', throttle_duration_sec=1.0)

    def _note_rack_force(self) -> None:
        if self._config.load.mode != 'external':
            self.get_logger().info(
                "rack force commands act only with load.mode 'external' "
                "(ros2 param set <node> load.mode external)", once=True)

    # Services (executor thread) -------------------------------------------------------------

    def _on_reset(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        """Return to the initial state with the commands of the current parameters.

        Simulated time goes on (``sim_time`` never goes back); the next tick starts from
        the initial state and says so (``applied_commands`` with frame_id 'reset').
        """
        with self._between_ticks():
            sim = self._sim
            self._steps_before_reset += sim.steps
            self._reset_pending = True
            sim.reset()
            self._commands = self._initial_inputs(self._config)
            self._last_drive_ns, self._timed_out = None, False  # the initial commands hold anew from the next tick
            if self._diverged_reason:
                self.get_logger().info('reset: recovered from the diverged state')
            self._diverged_reason = ''
            self._pacer.start()
            at = self._time_ref_ns()
        response.success = True
        response.message = f'reset to the initial state at simulated time {at} ns'
        return response

    def _on_pause(self, request: SetBool.Request, response: SetBool.Response) -> SetBool.Response:
        """Pause (data true) or resume (data false) the simulation."""
        with self._between_ticks():
            if request.data != self._paused:
                self._paused = request.data
                if not self._paused:
                    self._pacer.start()
            paused = self._paused
        response.success = True
        response.message = 'paused' if paused else 'running'
        return response

    @property
    def failure(self) -> BaseException | None:
        """What ended the tick thread (an error while ticking, or a namesake found at start);
        None while it runs. :func:`serve` raises it in the thread that serves the callbacks."""
        return self._failure

    # The tick thread ------------------------------------------------------------------------

    def _run(self) -> None:
        """Tick at the publish rate on the steady clock until stopped.

        A command wakes the thread for a tick at once (at most one early tick per half
        period), so that the first output reflecting it does not wait for the next regular
        tick; the regular ticks then go on a period after it. A late tick (or every tick at
        real-time factor 0) follows the previous one at once.
        """
        last = time.monotonic()
        next_tick = last + self._period
        try:
            while not self._stop.is_set():
                now = time.monotonic()
                if next_tick <= now:
                    # Late (or as fast as possible): tick again at once, the pacer integrates the time
                    # elapsed; a waiting callback gets the lock first (a lock does not queue its waiters).
                    while self._waiting and not self._stop.is_set():
                        time.sleep(YIELD)
                    start = now
                else:
                    start = self._sleep_until_tick(next_tick, last)
                with self._lock:
                    if self._stop.is_set():
                        break
                    self._wake.clear()  # the commands received so far are this tick's
                    self._tick()
                next_tick = next_tick + self._period if start >= next_tick else start + self._period
                last = start
        except Exception as err:  # noqa: BLE001 - reported in the main thread
            if not self.context.ok():
                return  # shutting down (Ctrl-C during a publish): not an error
            if not isinstance(err, StartupError):
                self.get_logger().error('tick thread failed:\n' + traceback.format_exc())
            self._failure = err

    def _sleep_until_tick(self, next_tick: float, last: float) -> float:
        """Sleep until ``next_tick``, or until a command asks for a tick (not before half a period
        after the ``last`` one); return the steady-clock time of the tick [s]."""
        while not self._stop.is_set():
            now = time.monotonic()
            if now >= next_tick:
                return now
            if self._wake.is_set():
                soonest = last + EARLY_TICK * self._period
                if now >= soonest:
                    return now
                time.sleep(min(soonest, next_tick) - now)
            else:
                self._wake.wait(next_tick - now)
        return time.monotonic()

    def _tick(self) -> None:
        """One tick: inputs, integration, outputs; diagnostics and status when due."""
        sim = self._sim
        now = time.monotonic()
        if not (self._paused or sim.diverged):
            stamp_ns = self._rule_now_ns()
            inputs = self._inputs_for_tick(stamp_ns)
            self._layout.apply(sim, inputs.torque, inputs.rack_force, inputs.preload)
            try:
                self._pacer.tick(sim.advance, self._stop.is_set)
            except DivergedError as err:
                self._diverged_reason = str(err)
                self.get_logger().error(f'{err}; outputs stopped: ~/reset starts again from the initial state with '
                                        f'the commands of the parameters (if those diverged too, set others first)')
                self._publish_diagnostics()
            else:
                if self._stop.is_set():
                    return  # stopped inside the tick: nothing more is published
                self._publish(inputs, stamp_ns)
        if now < self._grace_end and now >= self._next_namesake_check:
            self._next_namesake_check = now + NAMESAKE_CHECK
            self._raise_if_namesake()  # still starting: the newcomer refuses
        if now >= self._next_diagnostics:
            self._next_diagnostics = max(self._next_diagnostics + self._config.node.diagnostics_period, now)
            self._check_namesakes()
            self._publish_diagnostics()
        period = self._config.node.status_period
        if period > 0 and now >= self._next_status:
            self._next_status = max(self._next_status + period, now)
            self._log_status(now)

    def _inputs_for_tick(self, now_ns: int) -> Inputs:
        """The commands, or the safe ones once the drive commands timed out (logged once).

        The initial commands (at start, after a reset) hold from the stamp of the first tick
        that runs on them, which ``applied_commands`` shows.
        """
        if self._last_drive_ns is None:
            self._last_drive_ns = now_ns
        start = CommandTimeout.hold_start(self._last_drive_ns, now_ns)
        if start != self._last_drive_ns:
            if self._timeout.enabled and not self._timed_out:
                self.get_logger().warning(
                    f'ROS time went back {(self._last_drive_ns - now_ns) * 1e-9:.9g} s before the last drive command '
                    f'(a /clock restarted, the system clock stepped): its command timeout counts from now')
            self._last_drive_ns = start
        if not self._timed_out and self._timeout.expired(self._last_drive_ns, now_ns):
            self._timed_out = True
            self._commands = inputs_in_force(self._commands, self._last_drive_ns, now_ns, self._timeout)
            self.get_logger().warning(
                f'no torque or rack force command for {self._timeout.timeout_ns * 1e-9:g} s '
                '(input.command_timeout): torque 0, rack force 0 until the next command',
                throttle_duration_sec=LOG_THROTTLE)
        return self._commands

    def _time_ref_ns(self) -> int:
        """Simulated time [ns]: steps since the node started (across resets) times the step."""
        return (self._steps_before_reset + self._sim.steps) * self._step_ns

    def _publish(self, inputs: Inputs, stamp_ns: int) -> None:
        """Publish the tick's outputs (TIMEBASE.md): one stamp, ``sim_time`` last.

        Args:
            inputs: Torque [N m], rack force [N] and preload [m] held over the tick.
            stamp_ns: ROS time of the tick [ns] (simulated time when the twin publishes /clock).
        """
        out = self._out
        time_ref = self._time_ref_ns()
        if self._clock_pub is not None:
            stamp_ns = time_ref
        if self._sensor.enabled:
            out.fill(self._sensor.measure(time_ref, self._sim.snapshot()), stamp_ns, time_ref)
        else:  # the model's state itself, written straight into the messages
            out.fill_from(self._sim, stamp_ns, time_ref)
        if self._clock_pub is not None:
            self._clock_pub.publish(out.clock.encode())
        self._joint_pub.publish(out.joint_states.encode())
        self._mesh_pub.publish(out.mesh_states.encode())
        self._contact_pub.publish(out.contact.encode())
        self._dte_pub.publish(out.dte.encode())
        if self._reset_pending or inputs != self._last_inputs:
            self._applied_pub.publish(out.applied_commands(inputs, self._reset_pending, stamp_ns))
            self._last_inputs, self._reset_pending = inputs, False
        self._sim_time_pub.publish(out.sim_time.encode())

    def _check_namesakes(self) -> None:
        """Say loudly (log once, diagnostics ERROR) while another node has this node's name."""
        count = self._namesake_count()
        if count and not self._namesakes:
            self.get_logger().error(
                f'another node named {self.get_fully_qualified_name()} appeared in the ROS graph: '
                'the outputs of both interleave on the same topics; stop one or rename it')
        elif self._namesakes and not count:
            self.get_logger().info(f'the other node named {self.get_fully_qualified_name()} is gone')
        self._namesakes = count

    def _publish_diagnostics(self) -> None:
        array = DiagnosticArray()
        array.header.stamp = stamp(self._rule_now_ns())
        array.status = [self._diagnostic_status()]
        self._diag_pub.publish(array)
        self._sim.reset_min_gap()

    def _log_status(self, now: float) -> None:
        sim_now = self._time_ref_ns()
        wall = now - self._status_mark[0]
        rtf = (sim_now - self._status_mark[1]) * 1e-9 / wall if wall > 0 else 0.0
        self._status_mark = (now, sim_now)
        state = 'DIVERGED ' if self._diverged_reason else ''
        self.get_logger().info(state + status_line(self._sim.snapshot(), rtf, self._paused, self._layout,
                                                   self._preload_now(), sim_now * 1e-9))

    def _preload_now(self) -> float:
        """The simulator's current value of the preload channel (0 for a kind without one)."""
        preload = self._layout.preload
        return 0.0 if preload is None else get_command(self._sim, preload.name)

    def _clock_notes(self) -> list[str]:
        """:func:`clock_notes` of ROS time now; the first of a spell is logged too."""
        clock = self.get_clock()
        active = self._clock_pub is None and clock.ros_time_is_active
        now = clock.now().nanoseconds if active else 0
        notes = clock_notes(active, now, self._diagnostics_ros_ns, self._timeout.enabled)
        self._diagnostics_ros_ns = now if active else None
        if notes and not self._clock_warned:
            self.get_logger().warning(notes[0])
        self._clock_warned = bool(notes)
        return notes

    def _diagnostic_status(self) -> DiagnosticStatus:
        window = self._pacer.window()
        snap: Snapshot = self._sim.snapshot()
        target = self._config.node.real_time_factor
        mesh_names = self._layout.mesh_names
        separated = [m for m, gap in zip(mesh_names, self._sim.min_gap, strict=True) if gap <= 0]
        rejected = sum(self._rejected.values())
        new_rejected, self._rejected_reported = rejected - self._rejected_reported, rejected
        level, notes = DiagnosticStatus.OK, []
        if self._diverged_reason:
            level = DiagnosticStatus.ERROR
            notes = [f'diverged ({self._diverged_reason}); ~/reset starts again from the initial state']
        elif self._paused:
            notes.append('paused')
        else:
            notes.extend(pacing_notes(window, target, self._config.node.publish_rate))
            if window.overruns:
                notes.append(f'{window.overruns} overruns')
            if separated:
                notes.append('separation in ' + ', '.join(separated))
            if new_rejected:
                notes.append(f'{new_rejected} inputs rejected')
            if self._timed_out:
                notes.append(f'command timeout ({self._timeout.timeout_ns * 1e-9:g} s): torque 0, '
                             'rack force 0')
            notes.extend(self._clock_notes())
            if notes:
                level = DiagnosticStatus.WARN
        if self._namesakes:
            level = DiagnosticStatus.ERROR
            notes.insert(0, f'{self._namesakes} other node(s) named {self.get_fully_qualified_name()}')
        name = self.get_fully_qualified_name()
        values = {
            'simulated time [s]': f'{self._time_ref_ns() * 1e-9:.9f}',
            'real-time factor requested': f'{target:g}',
            'real-time factor achieved': f'{window.real_time_factor:.4f}',
            'tick rate [Hz]': f'{window.ticks / window.wall_time:.1f}' if window.wall_time > 0 else '0',
            'tick interval mean [s]': f'{window.mean_interval:.6f}',
            'tick jitter [s]': f'{window.jitter:.6f}',
            'tick interval max [s]': f'{window.max_interval:.6f}',
            'busy fraction': f'{window.busy / window.wall_time:.3f}' if window.wall_time > 0 else '0',
            'overruns': str(window.overruns),
            'overruns total': str(self._pacer.total_overruns),
            'dropped simulated time total [s]': f'{self._pacer.total_dropped:.6f}',
            'rejected inputs total': str(rejected),
            **{f'rejected {kind.value}': str(self._rejected[kind.value]) for kind in Command},
            'separation since last report': ', '.join(separated) or 'none',
            **{f'min gap {m} [m]': f'{gap:.4e}' for m, gap in zip(mesh_names, self._sim.min_gap, strict=True)},
            'contact': ' '.join(str(int(c)) for c in snap.contact),
            'diverged': 'true' if self._diverged_reason else 'false',
            'paused': 'true' if self._paused else 'false',
            'command timeout': 'expired' if self._timed_out else (
                'armed' if self._timeout.enabled else 'off'),
            'torque [N*m]': f'{snap.torque:g}',
            'mechanism': self._layout.kind.value,
            f'preload {self._layout.preload_text}': f'{self._preload_now():g}',
            'rack force [N]': f'{snap.rack_force:g}',
            'dte [m]': f'{snap.te:.6e}' if math.isfinite(snap.te) else 'nan',
            'namesakes in graph': str(self._namesakes),
        }
        return DiagnosticStatus(
            level=level,
            name=f'{name}: simulation',
            hardware_id=name,
            message='; '.join(notes) or 'running',
            values=[KeyValue(key=k, value=v) for k, v in values.items()],
        )


def _physical(config: Config) -> Config:
    """The part of a configuration the mechanism is built from (commands and node settings blanked)."""
    return dataclasses.replace(
        config, input=InputConfig(), preload=PreloadConfig(), node=NodeConfig(), topics=TopicsConfig(),
        load=dataclasses.replace(config.load, force=0.0),
    )


def _installed_urdf() -> Path | None:
    """The URDF installed with the package (share/antibacklash_ros/urdf), or None when not found."""
    try:
        from ament_index_python.packages import PackageNotFoundError, get_package_share_directory
    except ImportError:
        return None
    try:
        path = Path(get_package_share_directory('antibacklash_ros')) / 'urdf' / 'antibacklash.urdf'
    except (PackageNotFoundError, ValueError):
        return None
    return path if path.is_file() else None


def _unknown(name: str, fields: dict[str, object]) -> str:
    close = difflib.get_close_matches(name, list(fields), n=1)
    hint = f' (did you mean {close[0]}?)' if close else ''
    return f'{name}: unknown parameter{hint}; every parameter is a configuration field'


def _yaml_value(raw: str) -> object:
    """A ``-p`` value as rcl reads it (YAML)."""
    try:
        value = safe_load_yaml(raw)
    except yaml.YAMLError:
        return raw
    return raw if value is None else value


def _check_topic_names(config: Config) -> None:
    """Refuse an invalid ``topics.*`` name with one line (rclpy would raise a multi-line error)."""
    for info in iter_fields(config.topics, 'topics.'):
        try:
            validate_topic_name(info.default)
        except InvalidTopicNameException as err:
            reason = str(err).splitlines()[0].removeprefix('Invalid topic name: ').rstrip(':')
            raise StartupError(f'{info.name} = {info.default!r}: not a valid topic name ({reason})') from None


FAILURE_POLL = 0.1
"""Longest wait [s] of :func:`serve` for callbacks before it looks at the tick thread again."""


def serve(executor: Executor, node: AntibacklashTwin) -> None:
    """Serve the node's callbacks until ROS shuts down; raise the tick thread's failure here.

    The twin runs on rclpy's EventsExecutor: it dispatches a command in about a tenth of
    the CPU that the SingleThreadedExecutor's wait-set rebuild costs (README, "Node"), which
    matters for a servo stack streaming commands at the tick rate. That executor takes no
    guard condition, so the tick thread's failure is looked at between waits instead.
    """
    while rclpy.ok(context=node.context):
        executor.spin_once(timeout_sec=FAILURE_POLL)
        if node.failure is not None:
            raise node.failure


def run(args: list[str]) -> int:
    """Run the twin until Ctrl-C or SIGTERM (``antibacklash_twin`` / ``antibacklash-twin``).

    Args:
        args: The process arguments (``sys.argv``).

    Returns:
        0 after a clean shutdown, 2 when the node cannot start as configured (one line on
        the log), 1 when it failed while running.
    """
    startup.restore_interrupts()
    # The tick thread runs Python back to back at real_time_factor 0: let the executor thread have
    # the GIL within a millisecond when a command arrives (the default is 5 ms).
    sys.setswitchinterval(0.001)
    try:
        rclpy.init(args=args)
    except KeyboardInterrupt:
        return 0
    except Exception as err:  # noqa: BLE001 - rcl refuses the arguments (e.g. a malformed remap)
        line = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
        rclpy.logging.get_logger(NODE_NAME).fatal(f'cannot start: invalid ROS arguments: {line}')
        return 2
    node = None
    status = 0
    executor = EventsExecutor()
    try:
        node = AntibacklashTwin(command_line=args)
        executor.add_node(node)
        serve(executor, node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (ConfigError, InvalidParameterTypeException, InvalidParameterValueException) as err:
        rclpy.logging.get_logger(NODE_NAME).fatal(f'cannot start: {err}')
        status = 2
    except Exception:  # noqa: BLE001 - a failure of the tick thread, already logged with its traceback
        if node is not None and node.failure is not None:
            status = 1
        elif rclpy.ok():
            raise
    finally:
        with contextlib.suppress(KeyboardInterrupt):  # a second Ctrl-C (ros2 launch sends one too)
            if node is not None:
                node.destroy_node()
            executor.shutdown()
            rclpy.try_shutdown()
    return status


def main(args: list[str] | None = None) -> int:
    """Entry point kept for ``python -m antibacklash_ros.node.twin_node``; see :func:`startup.main`."""
    return startup.main(args)


if __name__ == '__main__':
    raise SystemExit(main())
