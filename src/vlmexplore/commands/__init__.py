"""The ``vlmexplore`` command line: one module per group of sub-commands.

Each module defines ``register(subparsers)``; ``main`` lists them in ``COMMAND_MODULES``. Library code
never imports a command module: helpers that commands share live in the library.
"""
