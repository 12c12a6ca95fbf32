"""``python -m socbounds``: the command line."""

from socbounds.cli import main

main()
