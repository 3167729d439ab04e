"""The core commands of the ``quadfield`` command line, one module per group."""
