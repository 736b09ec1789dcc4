"""`--gui`: the replay in PyBullet's own window, when there is a display to open it on.

pybullet's GUI, when it cannot reach an X server, prints "cannot connect to X server" and
ends the whole process (exit status 1, no exception to catch). So the display is checked
first, the way pybullet itself opens it (XOpenDisplay through libX11), and without one the
caller gets GuiUnavailable with a message that says what to do instead.

World always connects with p.DIRECT (world/sim.py); for the window, the connection call is
redirected to p.GUI while that one World is built. (A `connection` argument on World would
make this unnecessary; world/ is not this module's to change.)
"""
from __future__ import annotations

import contextlib
import ctypes
import ctypes.util
import os
import sys
import time
from typing import Iterator, Sequence

import treetamp.world  # noqa: F401,I001  (first: it imports pybullet without its banner)
import pybullet as p  # noqa: E402

from treetamp.viz.camera import Camera, frame_plan
from treetamp.viz.frames import replay_world
from treetamp.viz.replay import Timeline, build_timeline, show_pose
from treetamp.world.scenario import SceneSpec
from treetamp.world.sim import World

PAUSE_S = 1.0          # between two loops of the replay


class GuiUnavailable(RuntimeError):
    """No window can be opened here; the message says why and what to use instead."""


def display_problem() -> str | None:
    """None when a window can be opened, else why not (checked without touching pybullet)."""
    if sys.platform in ("darwin", "win32"):
        return None                      # pybullet opens its own native window there
    disp = os.environ.get("DISPLAY")
    if not disp:
        return "no display (DISPLAY is not set)"
    lib = ctypes.util.find_library("X11")
    if lib is None:
        return "no X11 library (libX11) to open the display with"
    try:
        x11 = ctypes.CDLL(lib)
        x11.XOpenDisplay.argtypes = [ctypes.c_char_p]
        x11.XOpenDisplay.restype = ctypes.c_void_p
        x11.XCloseDisplay.argtypes = [ctypes.c_void_p]
        handle = x11.XOpenDisplay(disp.encode())
    except OSError as e:
        return f"cannot load libX11: {e}"
    if not handle:
        return f"cannot open the display {disp!r}"
    x11.XCloseDisplay(handle)
    return None


@contextlib.contextmanager
def _direct_means_gui() -> Iterator[None]:
    real = p.connect

    def connect(method, *args, **kwargs):
        if method != p.DIRECT:
            return real(method, *args, **kwargs)
        cid = real(p.GUI, *args, **kwargs)
        # Loading with the window drawing after every call is slow (minutes on software GL).
        if cid >= 0:
            p.configureDebugVisualizer(p.COV_ENABLE_RENDERING, 0, physicsClientId=cid)
        return cid

    p.connect = connect
    try:
        yield
    finally:
        p.connect = real


def _connected(world: World) -> bool:
    try:
        return bool(p.getConnectionInfo(physicsClientId=world.cid)["isConnected"])
    except p.error:
        return False


def play(world: World, timeline: Timeline, loops: int | None = None, realtime: bool = True) -> int:
    """Show the timeline on `world`, `loops` times (None: until the window closes); returns loops shown."""
    shown = 0
    while loops is None or shown < loops:
        due = time.perf_counter()
        for pose in timeline.poses:
            if not _connected(world):
                return shown
            show_pose(world, pose)
            # Sleep to the frame's deadline, not for its duration: a slow window (software
            # OpenGL) then drops time from the pauses instead of stretching the replay.
            due += pose.seconds
            if realtime:
                time.sleep(max(0.0, due - time.perf_counter()))
        shown += 1
        if realtime and (loops is None or shown < loops):
            time.sleep(PAUSE_S)
    return shown


def _rendering(world: World, on: bool) -> None:
    p.configureDebugVisualizer(p.COV_ENABLE_RENDERING, int(on), physicsClientId=world.cid)


def aim(world: World, cam: Camera) -> None:
    """The window's camera at the GIF's view, without the side panels."""
    p.configureDebugVisualizer(p.COV_ENABLE_GUI, 0, physicsClientId=world.cid)
    p.resetDebugVisualizerCamera(cam.distance, cam.yaw, cam.pitch, cam.target, physicsClientId=world.cid)


def play_gui(spec: SceneSpec, segments: Sequence, loops: int | None = None) -> int:
    """Open PyBullet's window and replay the plan until the window is closed (or `loops` times).

    Raises GuiUnavailable when no display can be opened."""
    why = display_problem()
    if why is not None:
        raise GuiUnavailable(f"--gui needs a display: {why}. Run it on a desktop session, over "
                             "`ssh -X`, or under `xvfb-run`; or write the replay to a file with "
                             "--gif FILE.gif")
    with _direct_means_gui():
        world = replay_world(spec)
    try:
        timeline = build_timeline(world, segments)
        aim(world, frame_plan(world, timeline.base_path))
        show_pose(world, timeline.poses[0])
        _rendering(world, True)
        return play(world, timeline, loops)
    except KeyboardInterrupt:
        return 0
    finally:
        world.close()
