"""One module per CLI subcommand, each exposing ``add_subparser(subparsers)`` (cantools style)."""
