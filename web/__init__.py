"""The browser view of a run, with viser: live from the bus, or replay of a recorded run.

``fleet view DIR`` (:func:`web.replay.main`) replays a run folder; ``fleet run`` serves the
live view. From Python::

    from web import open_replay
    viewer = open_replay("runs/test1", port=8080)   # serving; viewer.stop() ends it
    both = open_compare(["runs/a", "runs/b"], layout="grid")   # several runs, one timeline
"""

from web.compare import CompareViewer, open_compare
from web.frame import Frame, PayloadFrame, RecordingFrames
from web.replay import ReplayViewer, open_replay
from web.scene import FleetScene
from web.server import start_server, stop_server, url
from web.viewer import Viewer

__all__ = [
    "CompareViewer",
    "FleetScene",
    "Frame",
    "PayloadFrame",
    "RecordingFrames",
    "ReplayViewer",
    "Viewer",
    "open_compare",
    "open_replay",
    "start_server",
    "stop_server",
    "url",
]
