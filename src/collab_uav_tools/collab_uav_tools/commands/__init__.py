"""One module per ``collab-uav`` subcommand, each with ``run(argv) -> exit status``."""
