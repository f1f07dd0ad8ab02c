"""Benchmark: can the twin node hold its real-time pacing at 1 kHz on this machine?

Starts the node in a child process (its own ROS domain, localhost only), lets
it warm up, then for a measuring window records from a subscriber in this
process the arrival times and stamps of ``joint_states`` and the node's
``/diagnostics``, and from ``/proc`` the CPU time of the child. Prints one
row per case:

* achieved real-time factor: simulated time advanced (stamps) / wall time;
* message rate and arrival jitter (standard deviation and worst interval)
  seen by the subscriber;
* the node's own tick jitter, overruns and dropped simulated time;
* CPU used by the node (fraction of one core).

Run: ``. ./env.sh && .venv/bin/python benchmarks/bench_node_pacing.py [--duration 10]``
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


def cpu_seconds(pid: int) -> float:
    """User + system CPU time of a process so far [s] (from /proc/<pid>/stat)."""
    fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def run_case(label: str, extra: tuple[str, ...], rate: float, duration: float, warmup: float) -> dict:
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import JointState

    log = tempfile.NamedTemporaryFile(prefix='bench_twin_', suffix='.log', delete=False)  # noqa: SIM115
    cmd = [sys.executable, '-m', 'antibacklash_ros.node.twin_node', '--ros-args',
           '--params-file', str(REPO / 'config' / 'antibacklash.yaml'),
           '-p', f'node.publish_rate:={rate}', '-p', 'node.status_period:=0.0',
           '-p', f'node.diagnostics_period:={duration}', *extra]
    started = time.monotonic()
    proc = subprocess.Popen(cmd, cwd=REPO, stdout=log, stderr=subprocess.STDOUT)
    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node(f'bench_probe_{os.getpid()}', context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    arrivals: list[tuple[float, float]] = []
    diagnostics: list[dict[str, str]] = []
    recording = [False]

    def on_joints(msg: JointState) -> None:
        if recording[0]:
            arrivals.append((time.monotonic(), msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec))
        elif not arrivals:
            arrivals.append((time.monotonic(), -1.0))  # first message: the node is up

    def on_diag(msg: DiagnosticArray) -> None:
        if recording[0]:
            diagnostics.extend({kv.key: kv.value for kv in s.values} for s in msg.status)

    node.create_subscription(JointState, '/joint_states', on_joints, 100)
    node.create_subscription(DiagnosticArray, '/diagnostics', on_diag, 10)

    def spin_for(seconds: float, until=lambda: False) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end and not until():
            executor.spin_once(timeout_sec=0.01)

    try:
        spin_for(120.0, until=lambda: bool(arrivals))
        startup = time.monotonic() - started
        spin_for(warmup)
        arrivals.clear()
        recording[0] = True
        cpu0, wall0 = cpu_seconds(proc.pid), time.monotonic()
        spin_for(duration)
        spin_for(2 * duration, until=lambda: bool(diagnostics))  # the window's own report
        cpu1, wall1 = cpu_seconds(proc.pid), time.monotonic()
        recording[0] = False
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)
        proc.send_signal(signal.SIGINT)
        try:
            status = proc.wait(10)
        except subprocess.TimeoutExpired:
            proc.kill()
            status = proc.wait()
    times = [a for a, _ in arrivals]
    stamps = [s for _, s in arrivals]
    intervals = [b - a for a, b in zip(times, times[1:])]
    diag = diagnostics[-1] if diagnostics else {}
    return {
        'case': label,
        'startup [s]': f'{startup:.1f}',
        'rtf': f'{(stamps[-1] - stamps[0]) / (times[-1] - times[0]):.3f}' if len(times) > 1 else '-',
        'rate [Hz]': f'{(len(times) - 1) / (times[-1] - times[0]):.0f}' if len(times) > 1 else '-',
        'jitter [ms]': f'{1e3 * statistics.pstdev(intervals):.3f}' if intervals else '-',
        'worst [ms]': f'{1e3 * max(intervals):.2f}' if intervals else '-',
        'node jitter [ms]': f'{1e3 * float(diag.get("tick jitter [s]", "nan")):.3f}',
        'node rtf': diag.get('real-time factor achieved', '-'),
        'node ticks [Hz]': diag.get('tick rate [Hz]', '-'),
        'overruns': diag.get('overruns total', '-'),
        'dropped [s]': diag.get('dropped simulated time total [s]', '-'),
        'busy': diag.get('busy fraction', '-'),
        'CPU [core]': f'{(cpu1 - cpu0) / (wall1 - wall0):.2f}',
        'exit': str(status),
        'log': log.name,
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--duration', type=float, default=10.0, help='measuring window per case [s]')
    parser.add_argument('--warmup', type=float, default=2.0, help='time before measuring [s]')
    parser.add_argument('--rate', type=float, default=1000.0, help='node.publish_rate [Hz]')
    parser.add_argument('--case', action='append', choices=list(CASES), help='cases to run (all)')
    args = parser.parse_args()
    os.environ['ROS_DOMAIN_ID'] = str(1 + os.getpid() % 101)
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    rows = [run_case(c, CASES[c], args.rate, args.duration, args.warmup) for c in args.case or CASES]
    print(f'\nnode pacing at {args.rate:g} Hz publishing, {args.duration:g} s windows, '
          f'{os.cpu_count()} CPUs')
    keys = [k for k in rows[0] if k != 'log']
    widths = {k: max(len(k), *(len(r[k]) for r in rows)) for k in keys}
    print('  '.join(k.ljust(widths[k]) for k in keys))
    for row in rows:
        print('  '.join(row[k].ljust(widths[k]) for k in keys))
    print('rtf, rate, jitter, worst: seen by a subscriber; node *: the node\'s /diagnostics over the '
          'window; CPU: node process, fraction of one core')
    return 0


if __name__ == '__main__':
    sys.exit(main())
