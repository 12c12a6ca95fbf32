"""``python -m socbounds``: the command line."""

from socbounds.cli import main

if __name__ == "__main__":  # not when a Dask worker process re-imports the main module
    main()
