"""The twin's output messages, filled from a simulator snapshot.

Message objects are allocated once and refilled every tick (publishing
serialises them at once). Conventions, documented in the README:

* ``joint_states`` (sensor_msgs/JointState): ``pinion1_joint``,
  ``pinion2_joint``, ``pinion3_joint`` [rad, rad/s, N m] and ``rack_joint``
  [m, m/s, N]. Pinion angles are the model's theta_i, each in its pinion's
  kinematic positive sense (rigid motion R1 theta1 = R2 theta2 = R3 theta3 = x):
  pinions 2 and 3 physically turn opposite to pinion 1, which the URDF encodes
  with opposite joint axes. Effort is the external load on the joint: the
  input torque T on pinion 1, 0 on the idlers, the force the load applies to
  the rack.
* ``mesh_states`` (sensor_msgs/JointState): ``mesh_12`` .. ``mesh_34`` with
  position x_ij [m] (Eq. 1), velocity dx_ij/dt [m/s], effort F_ij [N]
  (compressive positive).
* ``contact`` (std_msgs/Int8MultiArray): per mesh 1 drive-flank contact,
  0 separated (in the backlash), -1 back-flank contact.
* ``dte`` (std_msgs/Float64): dynamic transmission error x - R1 theta1 (Eq. 6) [m].

Stamps are simulated time [s since the node started]; they never go back,
not even across a reset.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from builtin_interfaces.msg import Time
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64, Int8MultiArray, MultiArrayDimension

from antibacklash_ros.node.commands import JOINT_NAMES, MESH_NAMES

if TYPE_CHECKING:
    from antibacklash_ros.model.simulator import Snapshot

CONTACT_SYMBOLS = {1: '+', 0: 'o', -1: '-'}
"""How the status line shows contact: drive flank, separated, back flank."""


def stamp(nanoseconds: int) -> Time:
    """Return a ``builtin_interfaces/Time`` for a time in integer nanoseconds."""
    sec, nsec = divmod(int(nanoseconds), 1_000_000_000)
    return Time(sec=sec, nanosec=nsec)


class OutputMessages:
    """The messages published each tick, refilled in place."""

    def __init__(self) -> None:
        self.joint_states = JointState(name=list(JOINT_NAMES))
        self.mesh_states = JointState(name=list(MESH_NAMES))
        self.contact = Int8MultiArray()
        self.contact.layout.dim = [MultiArrayDimension(label='mesh_12,mesh_13,mesh_24,mesh_34',
                                                       size=4, stride=4)]
        self.dte = Float64()
        self.clock = Clock()

    def fill(self, snap: Snapshot, nanoseconds: int) -> None:
        """Fill every message from a snapshot stamped ``nanoseconds`` of simulated time."""
        t = stamp(nanoseconds)
        y = snap.state
        js = self.joint_states
        js.header.stamp = t
        js.position = y[:4].tolist()
        js.velocity = y[4:].tolist()
        js.effort = [snap.torque, 0.0, 0.0, snap.applied_rack_force]
        ms = self.mesh_states
        ms.header.stamp = t
        ms.position = snap.mesh.tolist()
        ms.velocity = snap.mesh_rate.tolist()
        ms.effort = snap.force.tolist()
        self.contact.data = snap.contact.tolist()
        self.dte.data = snap.te
        self.clock.clock = t


def status_line(snap: Snapshot, real_time_factor: float, paused: bool = False) -> str:
    """Return the periodic one-line status.

    Args:
        snap: Current outputs of the simulator.
        real_time_factor: Achieved real-time factor over the last window.
        paused: The simulation is paused.

    Returns:
        E.g. ``t=1.250 s rtf=1.00 T=24 N*m delta1=2.000 um DTE=-1.920 um contact 12+ 13+ 24+ 34+``.
    """
    contact = ' '.join(f'{name[5:]}{CONTACT_SYMBOLS[int(c)]}' for name, c in zip(
        MESH_NAMES, snap.contact, strict=True))
    state = ' (paused)' if paused else ''
    return (
        f't={snap.time:.3f} s rtf={real_time_factor:.2f}{state} T={snap.torque:g} N*m '
        f'delta1={snap.delta1 * 1e6:.3f} um DTE={snap.te * 1e6:.3f} um contact {contact}'
    )
