"""One module per top-level ``mimic`` command (``add_arguments(parser)`` + ``run(args) -> int``)."""
