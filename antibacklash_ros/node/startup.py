"""Starting the twin process: quiet Ctrl-C, no orphan, the compile notice, ``-p`` arguments.

The executables ``antibacklash_twin`` / ``antibacklash-twin`` and ``python -m
antibacklash_ros.node`` enter at :func:`main`, which imports the node (rclpy, numba,
the model: seconds) only after it has made Ctrl-C quiet, so that an interrupt while
the process is still loading ends it without a traceback. No ROS import here.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import signal
import sys
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from collections.abc import Iterator, Sequence

COMPILE_SECONDS = 90
"""The longest numba compile of the integrator seen when nothing is cached [s]: 87 s was
reported after a ``colcon build`` without the install hook; today's kernel compiles in
5-10 s on the project's machines (``make colcon`` shows it)."""

_PR_SET_PDEATHSIG = 1


_quiet_exit: list[bool] = []
"""Non-empty once :func:`_exit_quietly` ran (a Ctrl-C while the process loads)."""


def _exit_quietly(signum: int, frame: object) -> None:
    _quiet_exit.append(True)
    raise SystemExit(0)


def quiet_interrupts() -> None:
    """Make SIGINT (Ctrl-C) end the process quietly until rclpy takes signals over."""
    signal.signal(signal.SIGINT, _exit_quietly)


_held: list[bool] = []
"""Non-empty while :func:`held_interrupts` holds Ctrl-C; True in it once one arrived."""


def _interrupt(signum: int, frame: object) -> None:
    """SIGINT: KeyboardInterrupt, or noted for later while :func:`held_interrupts` holds it."""
    if _held:
        _held[0] = True
        return
    raise KeyboardInterrupt


def restore_interrupts() -> None:
    """Make SIGINT raise KeyboardInterrupt again before ``rclpy.init``.

    rclpy's handler shuts the context down and then calls the handler it found: this one, which
    raises KeyboardInterrupt as the default one does, except while :func:`held_interrupts`
    holds it. (Installed before ``rclpy.init``: a ``signal.signal`` after it would replace
    rclpy's own handler.)
    """
    signal.signal(signal.SIGINT, _interrupt)


@contextlib.contextmanager
def held_interrupts() -> Iterator[None]:
    """Hold a Ctrl-C that arrives inside the block, and raise its KeyboardInterrupt at the end.

    Loading and compiling numba code calls back into Python from C (llvmlite's object cache);
    a KeyboardInterrupt raised inside such a callback cannot propagate: Python prints it as
    "Exception ignored ... Traceback" and the start goes on. Inside the block the interrupt
    waits for the end (rclpy has already shut its context down by then).
    """
    _held.append(False)
    try:
        yield
    finally:
        arrived = _held.pop()
    if arrived:
        raise KeyboardInterrupt


def end_with_parent() -> bool:
    """Ask Linux to send this process SIGTERM when its parent dies (no orphaned twin).

    Under ``ros2 launch`` or a test, a parent that is killed (or crashes) cannot stop its
    children; the kernel then does it. Elsewhere, or when the parent is already gone
    (adopted by init), nothing happens.

    Returns:
        True when the request is in place.
    """
    if not sys.platform.startswith('linux'):
        return False
    parent = os.getppid()
    if parent == 1:
        return False
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        if libc.prctl(_PR_SET_PDEATHSIG, int(signal.SIGTERM), 0, 0, 0) != 0:
            return False
    except (OSError, AttributeError):
        return False
    if os.getppid() != parent:  # the parent died before the request: do what it would have done
        os.kill(os.getpid(), signal.SIGTERM)
    return True


def integrator_cached() -> bool:
    """True when numba's cache of the model's compiled code exists for this Python.

    numba writes an index file (``*.nbi``) per compiled function beside the module's
    source (``__pycache__``) or under ``NUMBA_CACHE_DIR``; the make set-up and the
    ``colcon build`` / ``setup.py install`` hook fill it with
    :func:`antibacklash_ros.model.simulator.warm_up`. A cache that exists but is stale
    (a changed source) still recompiles: this only decides what the start-up line says.
    """
    tag = f'py{sys.version_info.major}{sys.version_info.minor}.nbi'
    model = Path(__file__).resolve().parents[1] / 'model'
    places = [model / '__pycache__']
    cache_dir = os.environ.get('NUMBA_CACHE_DIR')
    if cache_dir:
        places.append(Path(cache_dir))
    return any(next(place.rglob(f'*.{tag}'), None) is not None for place in places if place.is_dir())


def warm_up_notice(cached: bool) -> str:
    """The one log line said before the integrator is first run."""
    if cached:
        return ('preparing the integrator: compiled code cached, building its tables takes a few seconds '
                '(longer on a loaded machine)')
    return (f'compiling the integrator with numba (no cached copy): up to about {COMPILE_SECONDS} s on this '
            'first start after installing, then cached (make, colcon build and setup.py install '
            'compile it beforehand)')


def command_line_parameters(args: Sequence[str]) -> list[tuple[str, str]]:
    """The ``-p NAME:=VALUE`` / ``--param NAME:=VALUE`` pairs of the ROS arguments, in order.

    rcl drops a ``-p`` value silently when a ``--params-file`` gives the same parameter
    a value of another type (``-p pinion.mass:=heavy`` then runs on the file's mass), so
    the node checks these itself against the schema.

    A name may carry a node prefix (``twin:a.b``), as rcl allows.

    >>> command_line_parameters(['x', '--ros-args', '-p', 'a.b:=1', '-r', 'x:=y', '--param', 'n:c:=t'])
    [('a.b', '1'), ('n:c', 't')]
    """
    pairs: list[tuple[str, str]] = []
    in_ros_args = False
    items = list(args)
    i = 0
    while i < len(items):
        item = items[i]
        if item == '--ros-args':
            in_ros_args = True
        elif item == '--':
            in_ros_args = False
        elif in_ros_args and item in ('-p', '--param') and i + 1 < len(items):
            name, sep, value = items[i + 1].partition(':=')
            if sep:
                pairs.append((name, value))
            i += 1
        i += 1
    return pairs


def main(args: Sequence[str] | None = None) -> int:
    """Run the twin (see :func:`antibacklash_ros.node.twin_node.run`).

    Returns:
        The process exit status.
    """
    quiet_interrupts()
    end_with_parent()
    try:
        from antibacklash_ros.node.twin_node import run
    except Exception:
        # Python wraps what some hooks raise (a dataclass field's __set_name__: "Error calling
        # __set_name__", a RuntimeError): a Ctrl-C landing there is still a quiet end.
        if _quiet_exit:
            return 0
        raise
    if _quiet_exit:
        # the SystemExit was raised inside a callback from C while the modules loaded (importlib's
        # module-lock weakref callback: "Exception ignored in ... cb"), printed and lost: the node
        # would start after the Ctrl-C that should have ended it
        return 0
    return run(list(sys.argv if args is None else args))
