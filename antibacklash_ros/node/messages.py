"""The twin's output messages, filled from a simulator snapshot.

The messages are CDR buffers allocated once and refilled every tick
(:mod:`antibacklash_ros.node.wire`); their names and sizes come from the
mechanism's layout (:class:`~antibacklash_ros.node.layout.NodeLayout`), the
three-pinion kind's when none is given. Conventions, documented in the README:

* ``joint_states`` (sensor_msgs/JointState): the mechanism's joints in state
  order, e.g. ``pinion1_joint``, ``pinion2_joint``, ``pinion3_joint`` [rad,
  rad/s, N m] and ``rack_joint`` [m, m/s, N] for three pinions. Pinion angles
  are the model's theta_i, each in its pinion's kinematic positive sense
  (rigid motion R theta_i = x): pinions 2 and 3 of the paper's design
  physically turn opposite to pinion 1, which the URDF encodes with opposite
  joint axes. Effort is the external load on the joint (``Snapshot.effort``):
  the motor torque on an actuated pinion, 0 on an idler, the force the load
  applies to the rack.
* ``mesh_states`` (sensor_msgs/JointState): the mechanism's meshes (``mesh_12``
  .. ``mesh_34`` for three pinions) with position: the mesh coordinate [m]
  (Eq. 1), velocity its rate [m/s], effort the mesh force [N] (compressive
  positive).
* ``contact`` (std_msgs/Int8MultiArray): per mesh 1 drive-flank contact,
  0 separated (in the backlash), -1 back-flank contact.
* ``dte`` (std_msgs/Float64): dynamic transmission error, the mechanism's TE
  row (x - R1 theta1, Eq. 6, for three pinions) [m].
* ``applied_commands`` (sensor_msgs/JointState): in ``effort`` the inputs the
  simulator held over the tick (``NodeLayout.applied_names``; three pinions:
  ``pinion1_joint`` [N m], ``rack_joint`` [N], ``preload`` [m]);
  ``header.frame_id`` is ``'reset'`` when the tick started from a reset.
* ``sim_time`` (sensor_msgs/TimeReference): ``time_ref`` is the simulated time
  at the end of the tick in exact nanoseconds (steps since the node started,
  across resets, times the step), ``source`` the node's name; published last.

Every stamped output of a tick carries the same header stamp, the node's ROS
time at the tick (``/TIMEBASE.md`` of the project; the README's node section).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from builtin_interfaces.msg import Time

from antibacklash_ros.node.commands import RESET_FRAME_ID
from antibacklash_ros.node.layout import THREE_PINION_LAYOUT
from antibacklash_ros.node.wire import (
    ClockWire,
    Float64Wire,
    Int8MultiArrayWire,
    JointStateWire,
    TimeReferenceWire,
)

if TYPE_CHECKING:
    from antibacklash_ros.model.simulator import Simulator, Snapshot
    from antibacklash_ros.node.commands import Inputs
    from antibacklash_ros.node.layout import NodeLayout

CONTACT_SYMBOLS = {1: '+', 0: 'o', -1: '-'}
"""How the status line shows contact: drive flank, separated, back flank."""

CONTACT_LABEL = THREE_PINION_LAYOUT.contact_label
"""Label of the one dimension of ``contact`` for three pinions (``mesh_12,mesh_13,mesh_24,mesh_34``)."""


def stamp(nanoseconds: int) -> Time:
    """Return a ``builtin_interfaces/Time`` for a time in integer nanoseconds."""
    sec, nsec = divmod(int(nanoseconds), 1_000_000_000)
    return Time(sec=sec, nanosec=nsec)


class OutputMessages:
    """The messages published each tick, refilled in place (``encode()`` gives the bytes).

    Args:
        source: ``source`` of ``sim_time``: the node's fully qualified name.
        layout: Names and sizes of the mechanism's messages (three pinions if None).
    """

    def __init__(self, source: str, layout: NodeLayout | None = None) -> None:
        self.layout = layout = layout or THREE_PINION_LAYOUT
        self._bodies = layout.bodies
        self.joint_states = JointStateWire(layout.joint_names)
        self.mesh_states = JointStateWire(layout.mesh_names)
        self.contact = Int8MultiArrayWire(len(layout.mesh_names), layout.contact_label)
        self.dte = Float64Wire()
        self.clock = ClockWire()
        self.sim_time = TimeReferenceWire(source)
        self._applied = {reset: JointStateWire(layout.applied_names, RESET_FRAME_ID if reset else '',
                                               fields=('effort',)) for reset in (False, True)}

    def fill(self, snap: Snapshot, stamp_ns: int, time_ref_ns: int) -> None:
        """Fill the tick's outputs from a snapshot.

        Args:
            snap: The simulator's outputs at the end of the tick.
            stamp_ns: The tick's header stamp: ROS time [ns].
            time_ref_ns: Simulated time at the end of the tick [ns] (``/clock`` and ``sim_time``).
        """
        y = snap.state
        js = self.joint_states
        n = self._bodies
        js.position[:] = y[:n]
        js.velocity[:] = y[n:]
        js.effort[:] = snap.effort  # the external load on each joint, as the model defines it
        ms = self.mesh_states
        ms.position[:] = snap.mesh
        ms.velocity[:] = snap.mesh_rate
        ms.effort[:] = snap.force
        self.contact.data[:] = snap.contact
        self.dte.value[0] = snap.te
        self._set_times(stamp_ns, time_ref_ns)

    def fill_from(self, sim: Simulator, stamp_ns: int, time_ref_ns: int) -> None:
        """Fill the tick's outputs from the simulator's state now: what :meth:`fill` writes from
        ``sim.snapshot()``, written by the simulator straight into the messages.

        Args:
            sim: The simulator at the end of the tick.
            stamp_ns: The tick's header stamp: ROS time [ns].
            time_ref_ns: Simulated time at the end of the tick [ns] (``/clock`` and ``sim_time``).
        """
        js, ms = self.joint_states, self.mesh_states
        self.dte.value[0] = sim.write_outputs(js.position, js.velocity, js.effort, ms.position, ms.velocity,
                                              ms.effort, self.contact.data)
        self._set_times(stamp_ns, time_ref_ns)

    def _set_times(self, stamp_ns: int, time_ref_ns: int) -> None:
        self.joint_states.set_stamp(stamp_ns)
        self.mesh_states.set_stamp(stamp_ns)
        self.clock.set_stamp(time_ref_ns)
        self.sim_time.set_stamp(stamp_ns)
        self.sim_time.set_time_ref(time_ref_ns)

    def applied_commands(self, inputs: Inputs, reset: bool, stamp_ns: int) -> bytes:
        """``applied_commands`` of a tick: the inputs held over it (torque [N m], rack force [N], preload).

        Args:
            inputs: What the integrator was given.
            reset: The simulator was reset to its initial state before the tick's steps.
            stamp_ns: The tick's header stamp [ns].
        """
        msg = self._applied[reset]
        msg.set_stamp(stamp_ns)
        msg.effort[:] = self.layout.applied_efforts(inputs.torque, inputs.rack_force, inputs.preload)
        return msg.encode()


def status_line(snap: Snapshot, real_time_factor: float, paused: bool = False,
                layout: NodeLayout | None = None, preload: float | None = None,
                sim_time: float | None = None) -> str:
    """Return the periodic one-line status.

    Args:
        snap: Current outputs of the simulator.
        real_time_factor: Achieved real-time factor over the last window.
        paused: The simulation is paused.
        layout: The mechanism's layout (three pinions if None).
        preload: Value of its preload channel (``snap.delta1`` if None).
        sim_time: Simulated time shown [s] (``snap.time`` if None): the node's, which goes on
            across resets as ``sim_time`` does, where the simulator's starts again at 0.

    Returns:
        E.g. ``t=1.250 s rtf=1.00 T=24 N*m delta1=2.000 um DTE=-1.920 um contact 12+ 13+ 24+ 34+``
        (``preload_torque=36 N*m``, ``bias=18 N*m`` or no preload for the other kinds).
    """
    layout = layout or THREE_PINION_LAYOUT
    contact = ' '.join(f'{label}{CONTACT_SYMBOLS[int(c)]}' for label, c in zip(
        layout.mesh_labels, snap.contact, strict=True))
    state = ' (paused)' if paused else ''
    value = snap.delta1 if preload is None else preload
    if layout.preload is None:
        preload_text = ''
    elif layout.preload.unit == 'm':
        preload_text = f'{layout.preload.name.value}={value * 1e6:.3f} um '
    else:
        preload_text = f'{layout.preload.name.value}={value:g} {layout.preload.unit} '
    t = snap.time if sim_time is None else sim_time
    return (
        f't={t:.3f} s rtf={real_time_factor:.2f}{state} T={snap.torque:g} N*m '
        f'{preload_text}DTE={snap.te * 1e6:.3f} um contact {contact}'
    )
