"""Benchmark: does the twin node hold its pacing at 1 kHz, and at what CPU cost?

Starts the node in a child process (its own ROS domain, localhost only), lets it
warm up, then for a measuring window subscribes in this process to every output
(``--subscribe all``, the default: joint_states, mesh_states, contact, dte,
applied_commands, sim_time, /diagnostics) or only to joint_states and
/diagnostics, and reads the child's CPU time from ``/proc``. One row per case:

* rtf: simulated time advanced (``sim_time.time_ref``) over wall time;
* message rate and arrival jitter of ``sim_time`` (std and worst interval) seen here;
* the node's own tick jitter, overruns and dropped simulated time (/diagnostics);
* CPU used by the node process, all its threads (fraction of one core);
* the probe subscribes on rclpy's EventsExecutor (``--probe-executor events``, the default), as
  the node serves: with the SingleThreadedExecutor (``single``) the probe's own wait-set rebuild
  per message (about 0.5 ms) leaves it short of the node's messages on this 2-core machine, and
  the rate it reports is its own;
* for ``real_time_factor 0``: the same configuration's integrator alone in this process,
  advanced in chunks of one period (1 ms), just before and just after the node ran (mean),
  and the node's share of that speed, also per CPU second (a fair comparison when other
  processes share the machine: each side's speed divided by the CPU it had); and the
  integrator alone in chunks of ``MAX_CHUNK_PERIODS`` periods, the largest the node's pacer
  takes (``node/pacing.py``).

Run: ``. ./env.sh && .venv/bin/python benchmarks/bench_node_pacing.py [--duration 10] [--regimes]``
"""

from __future__ import annotations

import argparse
import os
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
CASES = {
    'default (exponential, wave), rtf 1': (),
    'rk4, wave, rtf 1': ('-p', 'integrator.method:=rk4'),
    'default, rtf 0 (as fast as possible)': ('-p', 'node.real_time_factor:=0.0'),
}
REGIME_CASES = {
    'regime: delta1 1 um': ('-p', 'preload.delta1:=1.0e-6'),
    'regime: delta1 0.5 um': ('-p', 'preload.delta1:=0.5e-6'),
    'regime: delta1 0 (floating branch)': ('-p', 'preload.delta1:=0.0'),
    'regime: reversals +-24 N m, delta1 0': ('-p', 'preload.delta1:=0.0', 'reversal'),
    'regime: back flank, 400 N m': ('-p', 'input.torque:=400.0'),
    'regime: end stop': ('-p', 'load.mode:=external', '-p', 'initial.speed:=0.0', '-p', 'travel.limits:=true',
                         '-p', 'initial.position:=0.0745', '-p', 'load.viscous:=20.0'),
    'regime: sharp switches': ('-p', 'stiffness.pinion_pinion.transition:=0.0',
                               '-p', 'stiffness.rack_pinion.transition:=0.0'),
    'regime: external load, viscous and Coulomb': ('-p', 'load.mode:=external', '-p', 'initial.speed:=0.0',
                                                   '-p', 'load.force:=-900.0', '-p', 'load.viscous:=50.0',
                                                   '-p', 'load.coulomb:=50.0'),
    'regime: resting, T 0, delta1 0': ('-p', 'input.torque:=0.0', '-p', 'preload.delta1:=0.0'),
    'regime: resting, T 0, delta1 10 nm': ('-p', 'input.torque:=0.0', '-p', 'preload.delta1:=1.0e-8'),
}
"""The regimes of benchmarks/bench_integrator.py (test/test_model_regimes.py) in the node, at real time
(``--regimes``). ``reversal``: this process publishes +-24 N m on /torque, reversing every 1.5 ms."""
REVERSAL_PERIOD = 1.5e-3
"""Half period of the torque square wave [s]."""


def cpu_seconds(pid: int) -> float:
    """User + system CPU time of a process (all threads) so far [s] (from /proc/<pid>/stat)."""
    fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def integrator_speed(extra: tuple[str, ...], period: float, seconds: float = 3.0) -> tuple[float, float]:
    """Real-time factor of the case's integrator alone, advanced in chunks of ``period``, and the
    CPU it had meanwhile (fraction of one core: less than 1 on a shared machine)."""
    from antibacklash_ros.config import load_config
    from antibacklash_ros.model.simulator import Simulator

    overrides = [a.replace(':=', '=') for a in extra if ':=' in a and 'real_time_factor' not in a]
    config = load_config(REPO / 'config' / 'antibacklash.yaml', overrides)
    sim = Simulator.from_config(config)
    sim.advance(period)
    start, cpu = time.perf_counter(), time.process_time()
    done = 0.0
    while time.perf_counter() - start < seconds:
        sim.advance(period)
        done += period
    wall = time.perf_counter() - start
    return done / wall, (time.process_time() - cpu) / wall


def run_case(label: str, extra: tuple[str, ...], rate: float, duration: float, warmup: float,
             subscribe: str, probe_executor: str = 'events') -> dict:
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.experimental import EventsExecutor
    from sensor_msgs.msg import JointState, TimeReference
    from std_msgs.msg import Float64, Int8MultiArray

    reversal = 'reversal' in extra
    extra = tuple(a for a in extra if a != 'reversal')
    fast = 'node.real_time_factor:=0.0' in extra
    alone_before = integrator_speed(extra, 1.0 / rate) if fast else (float('nan'), float('nan'))
    log = tempfile.NamedTemporaryFile(prefix='bench_twin_', suffix='.log', delete=False)  # noqa: SIM115
    cmd = [sys.executable, '-m', 'antibacklash_ros.node', '--ros-args',
           '--params-file', str(REPO / 'config' / 'antibacklash.yaml'),
           '-p', f'node.publish_rate:={rate}', '-p', 'node.status_period:=0.0',
           '-p', f'node.diagnostics_period:={duration}', *extra]
    started = time.monotonic()
    proc = subprocess.Popen(cmd, cwd=REPO, stdout=log, stderr=subprocess.STDOUT)
    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node(f'bench_probe_{os.getpid()}', context=context)
    executor = (EventsExecutor if probe_executor == 'events' else SingleThreadedExecutor)(context=context)
    executor.add_node(node)
    arrivals: list[tuple[float, int]] = []
    diagnostics: list[dict[str, str]] = []
    recording = [False]

    def on_sim_time(msg: TimeReference) -> None:
        if recording[0]:
            arrivals.append((time.monotonic(), msg.time_ref.sec * 10**9 + msg.time_ref.nanosec))
        elif not arrivals:
            arrivals.append((time.monotonic(), -1))  # first message: the node is up

    def on_diag(msg: DiagnosticArray) -> None:
        if recording[0]:
            diagnostics.extend({kv.key: kv.value for kv in s.values} for s in msg.status)

    node.create_subscription(TimeReference, '/sim_time', on_sim_time, 100)
    node.create_subscription(DiagnosticArray, '/diagnostics', on_diag, 10)
    node.create_subscription(JointState, '/joint_states', lambda m: None, 100)
    if subscribe == 'all':
        for topic, kind in (('/mesh_states', JointState), ('/contact', Int8MultiArray), ('/dte', Float64),
                            ('/applied_commands', JointState)):
            node.create_subscription(kind, topic, lambda m: None, 100)

    if reversal:
        torque_pub = node.create_publisher(Float64, '/torque', 10)
        sign = [1.0]

        def flip() -> None:
            sign[0] = -sign[0]
            torque_pub.publish(Float64(data=24.0 * sign[0]))

        node.create_timer(REVERSAL_PERIOD, flip)

    def spin_for(seconds: float, until=lambda: False) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end and not until():
            executor.spin_once(timeout_sec=0.01)

    try:
        spin_for(300.0, until=lambda: bool(arrivals))
        startup = time.monotonic() - started
        spin_for(warmup)
        arrivals.clear()
        recording[0] = True
        cpu0, wall0 = cpu_seconds(proc.pid), time.monotonic()
        spin_for(duration)
        cpu1, wall1 = cpu_seconds(proc.pid), time.monotonic()
        spin_for(2 * duration, until=lambda: bool(diagnostics))  # the window's own report
        recording[0] = False
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)
        proc.send_signal(signal.SIGINT)
        try:
            status = proc.wait(20)
        except subprocess.TimeoutExpired:
            proc.kill()
            status = proc.wait()
    times = [a for a, _ in arrivals]
    refs = [r for _, r in arrivals]
    intervals = [b - a for a, b in zip(times, times[1:])]
    rtf = (refs[-1] - refs[0]) * 1e-9 / (times[-1] - times[0]) if len(times) > 1 else float('nan')
    diag = diagnostics[-1] if diagnostics else {}
    row = {
        'case': label,
        'startup [s]': f'{startup:.1f}',
        'rtf': f'{rtf:.3f}',
        'rate [Hz]': f'{(len(times) - 1) / (times[-1] - times[0]):.0f}' if len(times) > 1 else '-',
        'jitter [ms]': f'{1e3 * statistics.pstdev(intervals):.3f}' if intervals else '-',
        'worst [ms]': f'{1e3 * max(intervals):.2f}' if intervals else '-',
        'node jitter [ms]': f'{1e3 * float(diag.get("tick jitter [s]", "nan")):.3f}',
        'node ticks [Hz]': diag.get('tick rate [Hz]', '-'),
        'overruns': diag.get('overruns total', '-'),
        'dropped [s]': diag.get('dropped simulated time total [s]', '-'),
        'busy': diag.get('busy fraction', '-'),
        'CPU [core]': f'{(cpu1 - cpu0) / (wall1 - wall0):.3f}',
        'integrator alone': '-',
        'share': '-',
        'share per CPU': '-',
        'alone, node chunks': '-',
        'exit': str(status),
        'log': log.name,
    }
    if fast:  # the integrator alone just before and just after the node ran (the machine may be shared)
        after = integrator_speed(extra, 1.0 / rate)
        alone, alone_cpu = 0.5 * (alone_before[0] + after[0]), 0.5 * (alone_before[1] + after[1])
        node_cpu = (cpu1 - cpu0) / (wall1 - wall0)
        row['integrator alone'] = f'{alone:.1f}'
        row['share'] = f'{rtf / alone:.2f}'
        row['share per CPU'] = f'{(rtf / node_cpu) / (alone / alone_cpu):.2f}'
        # the same integrator in the largest chunks the node's pacer takes at real-time factor 0
        from antibacklash_ros.node.pacing import MAX_CHUNK_PERIODS

        row['alone, node chunks'] = f'{integrator_speed(extra, MAX_CHUNK_PERIODS / rate)[0]:.1f}'
    return row


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--duration', type=float, default=10.0, help='measuring window per case [s]')
    parser.add_argument('--warmup', type=float, default=2.0, help='time before measuring [s]')
    parser.add_argument('--rate', type=float, default=1000.0, help='node.publish_rate [Hz]')
    parser.add_argument('--subscribe', choices=('all', 'joint_states'), default='all',
                        help='outputs subscribed to while measuring (default all)')
    parser.add_argument('--probe-executor', choices=('events', 'single'), default='events',
                        help="the probe's rclpy executor: EventsExecutor (default) or SingleThreadedExecutor")
    parser.add_argument('--case', action='append', choices=list(CASES) + list(REGIME_CASES),
                        help='cases to run (all of the defaults)')
    parser.add_argument('--regimes', action='store_true',
                        help='the integrator regimes instead of the default cases (separation, reversals, '
                             'back flank, end stop, sharp switches, external load)')
    args = parser.parse_args()
    cases = {**CASES, **REGIME_CASES}
    os.environ['ROS_DOMAIN_ID'] = str(1 + os.getpid() % 101)
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    chosen = args.case or (REGIME_CASES if args.regimes else CASES)
    rows = [run_case(c, cases[c], args.rate, args.duration, args.warmup, args.subscribe, args.probe_executor)
            for c in chosen]
    load = os.getloadavg()[0]
    print(f'\nnode pacing at {args.rate:g} Hz publishing, {args.duration:g} s windows, subscribed to '
          f'{args.subscribe} outputs ({args.probe_executor} executor), {os.cpu_count()} CPUs, load average '
          f'{load:.2f} at the end')
    keys = [k for k in rows[0] if k != 'log']
    widths = {k: max(len(k), *(len(r[k]) for r in rows)) for k in keys}
    print('  '.join(k.ljust(widths[k]) for k in keys))
    for row in rows:
        print('  '.join(row[k].ljust(widths[k]) for k in keys))
    print('rtf, rate, jitter, worst: sim_time seen by a subscriber; node *: the node\'s /diagnostics over '
          'the window; CPU: node process, fraction of one core; integrator alone: its real-time factor '
          'in chunks of one period in this process; share: rtf / integrator alone; share per CPU: the same '
          'per CPU second each had (node process / this process), which a shared machine does not bias; '
          'alone, node chunks: the integrator alone in chunks of MAX_CHUNK_PERIODS periods')
    return 0


if __name__ == '__main__':
    sys.exit(main())
