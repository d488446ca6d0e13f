"""One module per `reposelab` sub-command.

Each module defines NAME (the sub-command), HELP (one line), `add_arguments(parser)` and
`run(args) -> int` (the exit status). `app.cli` discovers them; adding a command is adding
a module here.
"""
