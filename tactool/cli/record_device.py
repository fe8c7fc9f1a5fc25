"""A `tactool record` subcommand; see tactool/cli/record.py."""
