"""The ``drake-crane`` command line: one module per subcommand, shared options in
``options``.
"""
