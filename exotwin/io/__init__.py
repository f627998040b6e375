"""Recordings: MCAP with ROS 2 message types (the only package that knows MCAP), and CSV motor logs."""

from exotwin.io.csv_log import MotorLog, read_motor_csv, write_motor_csv
from exotwin.io.mcap_io import TOPICS, Recorder, Recording, copy_with_labels, read_recording, recording_summary

__all__ = [
    "TOPICS",
    "MotorLog",
    "Recorder",
    "Recording",
    "copy_with_labels",
    "read_motor_csv",
    "read_recording",
    "recording_summary",
    "write_motor_csv",
]
