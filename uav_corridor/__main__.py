"""`python -m uav_corridor` is the `uav-corridor` command."""

from uav_corridor.cli.main import main

if __name__ == "__main__":
    main()
