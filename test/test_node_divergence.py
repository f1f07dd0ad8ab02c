"""A non-finite state: the twin stops its outputs, reports ERROR and recovers on reset.

With validated commands the core's integrator does not blow up, so the fault is
injected: the twin runs in this process (real DDS, its own context) and its
simulator's speed is set to infinity, as a numerical blow-up would leave it.
"""

from __future__ import annotations

import math

import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from node_support import Probe
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from antibacklash_ros.node.twin_node import AntibacklashTwin

NS = '/fault'


@pytest.fixture
def setup():
    probe = Probe()
    twin = AntibacklashTwin(context=probe.context, namespace=NS, parameter_overrides=[
        Parameter('stiffness.pinion_pinion.model', value='constant'),
        Parameter('stiffness.rack_pinion.model', value='constant'),
        Parameter('integrator.method', value='rk4'),
        Parameter('node.publish_rate', value=200.0),
        Parameter('node.diagnostics_period', value=0.1),
        Parameter('node.status_period', value=0.0),
    ])
    probe.executor.add_node(twin)
    joints = probe.record(JointState, f'{NS}/joint_states')
    diag = probe.record(DiagnosticArray, '/diagnostics')
    yield twin, probe, joints, diag
    twin.destroy_node()
    probe.close()


def level(diag) -> int:
    msg = diag.last
    return -1 if msg is None else msg.status[0].level


def test_divergence_stops_outputs_and_reset_recovers(setup):
    twin, probe, joints, diag = setup
    assert probe.spin_until(lambda: joints.count > 5 and level(diag) == DiagnosticStatus.OK, 20.0)
    twin.simulator.y[4] = math.inf  # what a blow-up leaves behind
    assert probe.spin_until(lambda: level(diag) == DiagnosticStatus.ERROR, 5.0)
    assert 'diverged' in diag.last.status[0].message
    count, reports = joints.count, diag.count
    assert probe.spin_until(lambda: diag.count >= reports + 3, 5.0)
    assert joints.count == count, 'no outputs while diverged'
    assert all(math.isfinite(v) for m in joints.messages for v in m.velocity)
    response = probe.call(Trigger, f'{NS}/antibacklash_twin/reset', Trigger.Request())
    assert response.success
    assert probe.spin_until(lambda: joints.count > count + 5 and level(diag) == DiagnosticStatus.OK, 5.0)
    assert all(math.isfinite(v) for v in joints.last.velocity)
