"""``python -m robocal`` runs the command line."""

from robocal.cli import main

main()
