"""Tracker (Open Source Physics) project files, ``.trk`` / ``.trz``.

Modules: :mod:`~robocal.tracker.osp_xml` (safe reading and the OSP XMLControl parser),
:mod:`~robocal.tracker.project` (the typed project, Tracker's image → world formulas) and
:mod:`~robocal.tracker.export` (Tracker's export of a track, and the bridge of a project's
coordinate system to a plane mapping).
"""
