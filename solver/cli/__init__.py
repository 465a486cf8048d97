"""The `defmove` command: argument parsing, the subcommands, one clip's apply pipeline, reports."""
