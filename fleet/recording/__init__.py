"""Recordings of runs: the MCAP file a run writes (:class:`Recorder`) and reads back
(:func:`load`), and the summary of metrics computed from it (:mod:`fleet.recording.summary`).
Imports no other layer of ``fleet``."""

from fleet.recording.mcap_file import RECORDING_FILE, SCENARIO_FILE, Recorder, write_error
from fleet.recording.reader import Recording, RecordingError, RobotTrack, differences, load

__all__ = ["RECORDING_FILE", "SCENARIO_FILE", "Recorder", "Recording", "RecordingError",
           "RobotTrack", "differences", "load", "write_error"]
