"""Measurement from video: decoding, tracking, Tracker import, pixels → plane millimetres.

Modules: :mod:`~robocal.measure.video` (PyAV frames with timestamps),
:mod:`~robocal.measure.tracks` (the Track value and TRACK.csv),
:mod:`~robocal.measure.track` (autotracker) with :mod:`~robocal.measure.subpixel` (its
sub-pixel refinement), :mod:`~robocal.measure.snap` (centring clicks on point-symmetric
markers), :mod:`~robocal.measure.tracker_files`
(Tracker .trk/.trz import: export and plane bridge) with :mod:`~robocal.measure.osp_xml` (safe
reading, OSP XML parser) and :mod:`~robocal.measure.tracker_project` (the typed project),
:mod:`~robocal.measure.plane` (stick + axes, homography),
:mod:`~robocal.measure.camera` (lens calibration), :mod:`~robocal.measure.render`
(synthetic phone video with ground truth) with :mod:`~robocal.measure.camera_model` (its
posed pinhole camera).
"""
