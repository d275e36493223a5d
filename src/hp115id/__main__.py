"""``python -m hp115id`` runs the command-line interface."""

from hp115id.cli import main

main()
