"""The `uav-corridor` command line."""
