"""Measurement from video: decoding, tracking, Tracker import, pixels → plane millimetres.

Modules: :mod:`~robocal.measure.video` (PyAV frames with timestamps),
:mod:`~robocal.measure.tracks` (the Track value and TRACK.csv),
:mod:`~robocal.measure.track` (autotracker), :mod:`~robocal.measure.tracker_files`
(Tracker .trk/.trz import), :mod:`~robocal.measure.plane` (stick + axes, homography),
:mod:`~robocal.measure.camera` (lens calibration), :mod:`~robocal.measure.render`
(synthetic phone video with ground truth).
"""
