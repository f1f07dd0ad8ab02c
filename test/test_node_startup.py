"""Starting and stopping the twin process: one-line refusals, the compile notice, clean signals.

Every refusal is checked as a user sees it: the exit status 2, exactly one FATAL line
naming the parameter, and no Python traceback in the output.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import signal
import subprocess
import sys
import threading
import time

import pytest
from node_support import CONSTANT_STIFFNESS, REPO, Probe, TwinProcess

from antibacklash_ros.node import startup
from antibacklash_ros.node.twin_node import START_GRACE

QUICK = (*CONSTANT_STIFFNESS, '-p', 'node.publish_rate:=200.0', '-p', 'node.status_period:=0.0')


def run_to_exit(args: list[str], tmp_path, timeout: float = 60.0) -> tuple[int, str]:
    proc = TwinProcess(args, tmp_path / 'twin.log')
    try:
        proc.proc.wait(timeout)
    except subprocess.TimeoutExpired:
        pass
    alive = proc.alive()
    status = proc.stop()
    assert not alive, f'the twin did not refuse to start: {proc.log()}'
    return status, proc.log()


def assert_one_line_refusal(status: int, log: str, *words: str) -> None:
    assert status == 2, log
    assert 'Traceback' not in log, log
    fatal = [line for line in log.splitlines() if '[FATAL]' in line]
    assert len(fatal) == 1, log
    assert all(w in fatal[0] for w in words), fatal[0]


@pytest.mark.parametrize(('args', 'words'), [
    # rcl drops a -p of another type than the file's silently; the node refuses it
    (['--params-file', str(REPO / 'config' / 'antibacklash.yaml'), '-p', 'pinion.mass:=heavy'],
     ('pinion.mass', 'heavy', 'number')),
    (['-p', 'pinion.mass:=heavy'], ('pinion.mass',)),
    (['-p', 'pinion.mas:=0.3'], ('pinion.mas', 'unknown parameter', 'did you mean pinion.mass')),
    (['-p', 'topics.torque:=bad name'], ('topics.torque', 'bad name', 'not a valid topic name')),
    (['-p', 'node.status_period:=1e-9'], ('node.status_period', 'at least 0.1')),
    (['-p', 'preload.delta1:=0.0005'], ('preload.delta1', 'input.max_preload')),
    (['-p', 'integrator.time_step:=1.5e-9'], ('integrator.time_step', 'nanoseconds')),
], ids=['file+mistyped -p', 'mistyped -p', 'unknown -p', 'bad topic name', 'status flood', 'preload bound',
        'time step ns'])
def test_bad_start_up_parameters_are_refused_with_one_line(tmp_path, args, words):
    status, log = run_to_exit(list(args), tmp_path)
    assert_one_line_refusal(status, log, *words)


def test_a_typo_in_a_parameter_file_is_refused_as_the_command_line_refuses_it(tmp_path):
    text = (REPO / 'config' / 'antibacklash.yaml').read_text().replace('      mass: 0.222', '      mas: 0.222', 1)
    assert 'mas: 0.222' in text
    path = tmp_path / 'typo.yaml'
    path.write_text(text)
    status, log = run_to_exit(['--params-file', str(path)], tmp_path)
    assert_one_line_refusal(status, log, 'pinion.mas', 'unknown parameter')
    cli = subprocess.run([sys.executable, '-m', 'antibacklash_ros.cli.main', 'simulate', '--config', str(path),
                          '--duration', '0.001', '--out', str(tmp_path / 'x.csv')], cwd=REPO,
                         capture_output=True, text=True, timeout=120)
    assert cli.returncode == 2 and 'pinion.mas' in cli.stderr, cli.stderr


def test_start_up_says_what_it_does_before_the_integrator_is_ready(tmp_path):
    twin = TwinProcess(list(QUICK), tmp_path / 'twin.log')
    try:
        deadline = time.monotonic() + 60.0
        while time.monotonic() < deadline and twin.alive() and 'running at' not in twin.log():
            time.sleep(0.1)
        log = twin.log()
    finally:
        assert twin.stop() == 0
    lines = log.splitlines()
    ready = next(i for i, line in enumerate(lines) if 'integrator ready in' in line)
    notice = [line for line in lines[:ready] if 'the integrator' in line]
    assert len(notice) == 1 and ('compiling' in notice[0] or 'preparing' in notice[0]), log
    assert ' s' in notice[0]  # the expected wait


@pytest.mark.parametrize('delay', [0.3, 1.5, 4.0])
def test_ctrl_c_at_any_moment_of_the_start_is_clean(tmp_path, delay):
    """While Python imports, while rclpy starts, while the integrator warms up or runs."""
    twin = TwinProcess(list(QUICK), tmp_path / 'twin.log')
    time.sleep(delay)
    twin.proc.send_signal(signal.SIGINT)
    try:
        status = twin.proc.wait(30)
    except subprocess.TimeoutExpired:
        status = None
    twin.stop()
    assert status == 0, twin.log()
    assert 'Traceback' not in twin.log()


@pytest.mark.filterwarnings('ignore::pytest.PytestUnraisableExceptionWarning')  # the lost one, not held
@pytest.mark.parametrize('held', [True, False])
def test_a_ctrl_c_inside_a_callback_from_compiled_code_is_held_to_the_end(held):
    """numba's code loading calls back into Python from C (llvmlite's object cache): a
    KeyboardInterrupt raised in such a callback is printed as "Exception ignored ... Traceback"
    and lost, and the start went on (seen once in ten runs of the Ctrl-C test above). Held, it
    is raised once the block ends; not held, it is lost, which is what the hold is for."""
    callback = ctypes.CFUNCTYPE(None)(lambda: time.sleep(0.3))  # the signal lands in here
    previous = signal.getsignal(signal.SIGINT)
    startup.restore_interrupts()
    raised, finished = [], []
    try:
        try:
            with startup.held_interrupts() if held else contextlib.nullcontext():
                threading.Timer(0.05, os.kill, (os.getpid(), signal.SIGINT)).start()
                callback()
                finished.append(True)
        except KeyboardInterrupt:
            raised.append(True)
    finally:
        signal.signal(signal.SIGINT, previous)
    assert finished == [True]  # the callback ran to its end either way
    assert raised == ([True] if held else [])


def test_sigterm_is_a_clean_shutdown(tmp_path):
    with TwinProcess(list(QUICK), tmp_path / 'twin.log') as twin:
        probe = Probe()
        try:
            probe.record_ticks(twin)
        finally:
            probe.close()
        twin.proc.send_signal(signal.SIGTERM)
        try:
            status = twin.proc.wait(30)
        except subprocess.TimeoutExpired:  # where it hangs: its stacks (faulthandler) in the log
            pytest.fail(f'still running 30 s after SIGTERM:\n{twin.dump_stacks()}')
        assert status == 0, twin.log()
    assert 'Traceback' not in twin.log()


@pytest.mark.parametrize('signum', [signal.SIGTERM, signal.SIGINT])
def test_a_signal_during_a_long_table_build_ends_the_start_there(tmp_path, signum):
    """At integrator.time_step 1e-7 the start's tables take 20-40 s here: a SIGTERM or Ctrl-C
    a second into them waited for all of them, then logged 'integrator ready' into a shut-down
    context ('Failed to publish log message to rosout'). It now ends between two tables."""
    twin = TwinProcess(['-p', 'node.publish_rate:=200.0', '-p', 'node.status_period:=0.0',  # wave stiffness
                        '-p', 'integrator.time_step:=1e-7'], tmp_path / 'twin.log')
    try:
        deadline = time.monotonic() + 60.0
        while time.monotonic() < deadline and twin.alive() and 'the integrator' not in twin.log():
            time.sleep(0.05)
        time.sleep(1.0)
        assert 'integrator ready' not in twin.log()  # still building: the case under test
        twin.proc.send_signal(signum)
        try:
            status = twin.proc.wait(15)  # one table at most (the one on the builder thread)
        except subprocess.TimeoutExpired:
            pytest.fail(f'still running 15 s after the signal:\n{twin.dump_stacks()}')
    finally:
        twin.stop()
    log = twin.log()
    assert status == 0, log
    assert 'integrator ready' not in log and 'rosout' not in log and 'Traceback' not in log, log


def test_a_runge_kutta_integrator_builds_no_tables_at_its_start():
    """integrator.method rk4 takes no tables; its start built them all the same (37 s at 1e-7)."""
    from antibacklash_ros.config import load_config
    from antibacklash_ros.model.simulator import Simulator

    sim = Simulator.from_config(load_config(overrides=['integrator.method=rk4', 'integrator.time_step=1e-6']))
    sim.prepare_start_tables()
    assert sim._tables is None
    exponential = Simulator.from_config(load_config(overrides=['integrator.time_step=1e-6']))
    exponential.prepare_start_tables()
    assert exponential._tables is not None and exponential._tables.count > 1  # what it is not for rk4


def test_no_orphan_when_the_parent_is_killed(tmp_path):
    """A launcher killed with SIGKILL cannot stop its children: the twin ends with it anyway."""
    pid_file = tmp_path / 'twin.pid'
    log = tmp_path / 'child.log'
    parent = subprocess.Popen([sys.executable, '-c', (
        'import subprocess, sys, time\n'
        f'p = subprocess.Popen([sys.executable, "-m", "antibacklash_ros.node", "--ros-args", '
        f'*{list(QUICK)!r}], stdout=open({str(log)!r}, "wb"), stderr=subprocess.STDOUT)\n'
        f'open({str(pid_file)!r}, "w").write(str(p.pid))\n'
        'time.sleep(600)\n')], cwd=REPO, env=dict(os.environ))
    try:
        deadline = time.monotonic() + 30.0
        while not (pid_file.exists() and pid_file.read_text()) and time.monotonic() < deadline:
            time.sleep(0.05)
        child = int(pid_file.read_text())
        while time.monotonic() < deadline and 'integrator' not in log.read_text(errors='replace'):
            time.sleep(0.05)  # the node is being built: well past the start-up's first lines
        parent.kill()
        parent.wait()
        deadline = time.monotonic() + 30.0
        while time.monotonic() < deadline and _running(child):
            time.sleep(0.1)
        alive = _running(child)
        if alive:
            os.kill(child, signal.SIGKILL)
        assert not alive, 'the twin outlived its killed parent'
    finally:
        if parent.poll() is None:
            parent.kill()


def _running(pid: int) -> bool:
    try:
        state = open(f'/proc/{pid}/stat').read().rsplit(')', 1)[1].split()[0]
    except OSError:
        return False
    return state != 'Z'


def test_a_second_node_of_the_same_name_is_refused(tmp_path):
    first = TwinProcess(list(QUICK), tmp_path / 'first.log')
    probe = Probe()
    try:
        ticks = probe.record_ticks(first)
        # past its own start-up grace (a twin still starting refuses a namesake too)
        start = ticks.messages[0].time_ref
        assert probe.spin_until(lambda: ticks.last.time_ref.sec - start.sec > START_GRACE + 1, 30.0)
        status, log = run_to_exit(list(QUICK), tmp_path)
        assert_one_line_refusal(status, log, 'another node named /antibacklash_twin')
        assert first.alive()
        count = ticks.count
        assert probe.spin_until(lambda: ticks.count > count + 5, 10.0)
        assert {m.source for m in ticks.messages} == {'/antibacklash_twin'}
    finally:
        probe.close()
        assert first.stop() == 0, first.log()


def test_a_namesake_appearing_later_is_reported_loudly(monkeypatch):
    """A namesake that appears after the twin's start-up grace (discovery was slow, or it was started
    later) is reported as soon as it appears: ERROR in /diagnostics, one ERROR line in the log."""
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
    from rclpy.parameter import Parameter

    from antibacklash_ros.node import twin_node
    from antibacklash_ros.node.twin_node import AntibacklashTwin

    monkeypatch.setattr(twin_node, 'START_GRACE', 0.0)

    probe = Probe()
    twin = AntibacklashTwin(context=probe.context, namespace='/dup', parameter_overrides=[
        Parameter('integrator.method', value='rk4'), Parameter('node.publish_rate', value=200.0),
        Parameter('node.diagnostics_period', value=0.1), Parameter('node.status_period', value=0.0)])
    probe.executor.add_node(twin)
    diag = probe.record(DiagnosticArray, '/diagnostics')
    other = rclpy.Context()
    rclpy.init(context=other)
    impostor = None

    def level() -> int:
        name = '/dup/antibacklash_twin: simulation'
        statuses = [s for m in list(diag.messages)[-1:] for s in m.status if s.name == name]
        return statuses[0].level if statuses else -1

    try:
        assert probe.spin_until(lambda: level() == DiagnosticStatus.OK, 20.0)
        impostor = rclpy.create_node('antibacklash_twin', namespace='/dup', context=other)
        assert probe.spin_until(lambda: level() == DiagnosticStatus.ERROR, 20.0)
        assert 'other node(s) named /dup/antibacklash_twin' in diag.last.status[0].message
        impostor.destroy_node()
        impostor = None
        assert probe.spin_until(lambda: level() == DiagnosticStatus.OK, 30.0)
    finally:
        if impostor is not None:
            impostor.destroy_node()
        rclpy.try_shutdown(context=other)
        twin.destroy_node()
        probe.close()


def test_a_namesake_found_while_starting_is_refused_even_after_the_first_ticks(tmp_path):
    """Discovery can lag the start check on a loaded machine: a namesake seen in the first
    START_GRACE seconds still makes the newcomer refuse (one line, exit 2)."""
    import rclpy

    other = rclpy.Context()
    rclpy.init(context=other)
    twin = None
    try:
        twin = TwinProcess(list(QUICK), tmp_path / 'twin.log')
        deadline = time.monotonic() + 60.0
        while time.monotonic() < deadline and twin.alive() and 'running at' not in twin.log():
            time.sleep(0.05)
        assert 'running at' in twin.log(), twin.log()  # it started: no namesake yet
        impostor = rclpy.create_node('antibacklash_twin', context=other)
        try:
            twin.proc.wait(START_GRACE + 10)
        except subprocess.TimeoutExpired:
            pass
        finally:
            impostor.destroy_node()
        alive = twin.alive()
        status = twin.stop()
        assert not alive, twin.log()
        assert_one_line_refusal(status, twin.log(), 'another node named /antibacklash_twin')
    finally:
        if twin is not None and twin.alive():
            twin.stop()
        rclpy.try_shutdown(context=other)


def _start_with(monkeypatch, module) -> int:
    """``startup.main`` with ``module`` standing for the node's module (no parent watch, no quiet
    exit yet); SIGINT's handler put back after it. Returns its status."""
    monkeypatch.setitem(sys.modules, 'antibacklash_ros.node.twin_node', module)
    monkeypatch.setattr(startup, 'end_with_parent', lambda: None)
    monkeypatch.setattr(startup, '_quiet_exit', [])
    previous = signal.getsignal(signal.SIGINT)
    try:
        return startup.main([])
    finally:
        signal.signal(signal.SIGINT, previous)


def test_a_ctrl_c_that_python_wraps_while_the_node_loads_is_still_quiet(monkeypatch):
    """Python wraps an exception raised inside a class attribute's __set_name__ in a RuntimeError
    ("Error calling __set_name__"): a Ctrl-C that landed there while the node's modules loaded (a
    dataclass field of the schema, seen once in CI at 0.3 s) ended in a traceback and status 1.
    It ends quietly with status 0."""
    import types

    class Hook:
        def __set_name__(self, owner, name):
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(0.2)  # the handler runs here, inside __set_name__

    class Loading(types.ModuleType):
        def __getattr__(self, name):
            type('Late', (), {'field': Hook()})  # as a dataclass of the schema is made
            raise AttributeError(name)

    assert _start_with(monkeypatch, Loading('twin_node')) == 0


@pytest.mark.filterwarnings('ignore::pytest.PytestUnraisableExceptionWarning')  # the lost SystemExit
def test_a_ctrl_c_lost_in_a_callback_while_the_node_loads_still_ends_the_start(monkeypatch):
    """A Ctrl-C 0.3 s into the start landed in importlib's module-lock weakref callback: the
    SystemExit was printed as "Exception ignored in ... cb" and lost, and the node started and
    ran on (CI: test_ctrl_c_at_any_moment_of_the_start_is_clean[0.3], status None)."""
    import types
    import weakref

    started = []

    class Loading(types.ModuleType):
        def __getattr__(self, name):
            if name != 'run':
                raise AttributeError(name)

            class Lock:
                pass

            def callback(ref):
                os.kill(os.getpid(), signal.SIGINT)
                time.sleep(0.2)  # the handler runs here, inside the weakref callback

            lock = Lock()
            ref = weakref.ref(lock, callback)
            del lock  # the callback runs (and swallows what the handler raises)
            assert ref() is None
            return lambda argv: started.append(argv) or 5

    assert _start_with(monkeypatch, Loading('twin_node')) == 0
    assert started == []
