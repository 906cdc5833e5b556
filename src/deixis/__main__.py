"""``python -m deixis`` runs the CLI."""

from deixis.cli.app import main

if __name__ == "__main__":
    main()
