"""``python -m robocal`` runs the command line."""

from robocal.entry import main

main()
