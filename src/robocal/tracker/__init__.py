"""Tracker (Open Source Physics) project files, ``.trk`` / ``.trz``.

Modules: :mod:`~robocal.tracker.osp_xml` (safe reading and the OSP XMLControl parser),
:mod:`~robocal.tracker.coords` (Tracker's coordinate system: image → world),
:mod:`~robocal.tracker.objects` (point-mass tracks and calibration tools),
:mod:`~robocal.tracker.project` (the typed project read from a file) and
:mod:`~robocal.tracker.export` (Tracker's export of a track, and the bridge of a project's
coordinate system to a plane mapping).
"""
